//! Control laws of EDAN's whole-body controller (paper Eq. (8), (9), (18)-(24)), the
//! momentum observer, mode and task state machines and the safety supervisor.
//!
//! Not written yet: this crate is filled by the control-laws issue. It will depend on
//! `edan-model` and clarabel only, never on IPC, files, threads, clocks or Python, so that
//! every law is a plain struct whose update takes time as an input.
