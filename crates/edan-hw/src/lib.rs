//! What hardware is: capability traits with a lifecycle (wheel encoders, the wheelchair's
//! analog port, the torque-controlled arm, the hand, the head switch, the 3D input device,
//! the depth camera), fixed-size message payloads and the one place where raw units are
//! converted to SI.
//!
//! Not written yet: this crate is filled by the hardware-abstraction issue.
