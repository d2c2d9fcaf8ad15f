//! Stage 2, the user: the head switch (debounced, rising edge), the events taken at the
//! tick boundary (mode, emergency stop, reset, grasp, tasks), the 3D input through the
//! manual map; and the mode manager those events drive.

use super::{Controller, Rejection};
use crate::messages::*;
use edan_control::{ManualCommand, ManualTarget};
use edan_hw::Edge;
use edan_hw::{GraspCommand, InputFrame, SensorFrame};
use edan_model::{Se3, update_frame_placement};

/// The user's command of this tick.
#[derive(Clone, Copy, Debug)]
pub struct UserCommand {
    /// The 3D input's axes (zero when invalid, stale, stopped or faulted), normalized.
    pub axes: [f64; 3],
    /// The manual map's command from them.
    pub manual: ManualCommand,
    /// The chair's odometry pose in F, `(x, y, θ)`.
    pub xi: [f64; 3],
    /// The same as a transform, C in F.
    pub x_chair_in_floor: Se3,
}

impl Controller {
    /// Stage 2. Inputs: the sensor frame (head switch), the input frame, the tick's events,
    /// whether the arm state is finite (modes that hold the arm need it).
    pub(super) fn take_inputs(&mut self, s: &SensorFrame, input: &InputFrame, events: &EventFrame, arm_ok: bool) -> UserCommand {
        if let Some(Edge::Pressed) = self.head_switch.update(s.head_switch.level != 0) {
            if !self.estop && self.supervisor.fault.is_none() {
                self.on_head_switch();
            }
        }
        for e in events.as_slice() {
            self.apply(e, arm_ok);
        }
        let valid = input.valid != 0 && input.axes.iter().all(|a| a.is_finite());
        if valid {
            self.last_input_tick = input.stamp.tick.max(self.last_input_tick);
        }
        let axes = if valid && !self.estop && self.supervisor.fault.is_none() { input.axes } else { [0.0; 3] };
        let manual = self.manual.update(axes);
        let xi = self.odometry.xi();
        let x_chair_in_floor = Se3::planar(xi);
        if let (Some(det), Some(i)) = (self.pending_door.take(), self.active_task) {
            self.door_in_floor = Some(det.transformed(&x_chair_in_floor).frames(&self.tasks[i].spec.door));
            self.tasks[i].door_arrived();
        }
        UserCommand { axes, manual, xi, x_chair_in_floor }
    }

    /// Whether `e` would be accepted now (the daemon answers the CLI with this before the
    /// event enters a tick; the tick applies exactly the accepted events).
    pub fn validate(&self, e: &Event) -> std::result::Result<(), Rejection> {
        let latched = || {
            if self.estop {
                Err("the emergency stop is latched: `edan reset` releases it")
            } else if self.supervisor.fault.is_some() {
                Err("a fault is latched (see `edan status`): `edan reset` clears it")
            } else {
                Ok(())
            }
        };
        match EventKind::from_u8(e.kind) {
            None => Err("unknown event code"),
            Some(EventKind::None) => Err("empty event"),
            Some(EventKind::SetMode) => {
                if Mode::from_u8(e.arg).ok_or("unknown mode code")? == Mode::Task {
                    return Err("the task mode is entered by starting a task: `edan task <name>`");
                }
                latched()
            }
            Some(EventKind::HeadSwitch) | Some(EventKind::Grasp) => latched(),
            Some(EventKind::Estop) | Some(EventKind::Shutdown) | Some(EventKind::Overrun) => Ok(()),
            Some(EventKind::Reset) => {
                if self.estop || self.supervisor.fault.is_some() {
                    Ok(())
                } else {
                    Err("nothing to reset: no emergency stop or fault is latched")
                }
            }
            Some(EventKind::TaskStart) => {
                if e.arg == 0 || e.arg as usize > self.tasks.len() {
                    return Err("unknown task code (see `edan task --help` for the configured tasks)");
                }
                latched()
            }
            Some(EventKind::TaskCancel) => {
                if self.active_task.is_some() {
                    Ok(())
                } else {
                    Err("no task is running")
                }
            }
        }
    }

    /// Hold the arm where it is: the targets at the measured pose (in C and in F), the
    /// admittance and the velocity PI reset.
    pub(super) fn hold_here(&mut self) {
        self.target.x_ee_d = update_frame_placement(&self.model, &mut self.data, self.ee);
        self.target.p_elbow_d = update_frame_placement(&self.model, &mut self.data, self.elbow).trans;
        self.elbow_home = self.target.p_elbow_d;
        self.target_in_floor = Se3::planar(self.odometry.xi()).mul(&self.target.x_ee_d);
        self.admittance.reset();
        self.velocity_pi.reset();
    }

    pub(super) fn enter(&mut self, mode: Mode) {
        self.mode = mode;
        self.contact_stop = None; // the user chose what comes next
        self.contact.reset();
        match mode {
            Mode::ManualArm => self.manual.target = ManualTarget::ArmTranslation,
            Mode::ManualBase => self.manual.target = ManualTarget::Chair,
            Mode::WholeBody => self.manual.target = ManualTarget::ArmTranslation,
            Mode::Hold | Mode::Following | Mode::Task => {}
        }
        if mode != Mode::Task {
            self.active_task = None;
        }
        self.hold_here();
    }

    fn on_head_switch(&mut self) {
        self.head_switch_presses = self.head_switch_presses.wrapping_add(1);
        match self.mode {
            Mode::ManualArm | Mode::ManualBase => {
                self.manual.on_head_switch();
                self.mode = if self.manual.target == ManualTarget::Chair { Mode::ManualBase } else { Mode::ManualArm };
                self.hold_here();
            }
            // Whole-body: the switch toggles the hand between translation and rotation.
            Mode::WholeBody => {
                self.manual.target = match self.manual.target {
                    ManualTarget::ArmTranslation => ManualTarget::ArmRotation,
                    _ => ManualTarget::ArmTranslation,
                };
            }
            Mode::Hold | Mode::Following | Mode::Task => {}
        }
    }

    fn apply(&mut self, e: &Event, arm_ok: bool) {
        if self.validate(e).is_err() {
            return; // the daemon only passes accepted events; a replayed file is checked again
        }
        match EventKind::from_u8(e.kind) {
            Some(EventKind::SetMode) => {
                if let Some(m) = Mode::from_u8(e.arg) {
                    if arm_ok {
                        self.enter(m);
                    }
                }
            }
            Some(EventKind::HeadSwitch) => self.on_head_switch(),
            Some(EventKind::Estop) => {
                self.estop = true;
                if arm_ok {
                    self.enter(Mode::Hold);
                } else {
                    self.mode = Mode::Hold;
                }
            }
            Some(EventKind::Reset) => {
                self.estop = false;
                self.supervisor.reset();
                if arm_ok {
                    self.enter(Mode::Hold);
                }
            }
            Some(EventKind::Overrun) => {
                self.supervisor.overrun(self.state.stamp.tick + 1);
                if arm_ok {
                    self.enter(Mode::Hold);
                }
            }
            Some(EventKind::Grasp) => self.grasp_cmd = if e.arg != 0 { GraspCommand::Close as u8 } else { GraspCommand::Open as u8 },
            Some(EventKind::TaskStart) => {
                if arm_ok {
                    self.enter(Mode::Task);
                    let i = e.arg as usize - 1;
                    self.tasks[i].restart();
                    self.active_task = Some(i);
                    self.trim = [0.0; edan_hw::ARM_DOF];
                    self.door_in_floor = None;
                    self.pending_door = None;
                }
            }
            Some(EventKind::TaskCancel) => {
                if arm_ok {
                    self.enter(Mode::Hold);
                }
            }
            Some(EventKind::None) | Some(EventKind::Shutdown) | None => {}
        }
    }
}
