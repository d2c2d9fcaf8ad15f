//! Stage 3, the arm's target: what the mode makes of the user's command — hold,
//! manual-arm (the input twist integrated in C), whole-body (translation integrated in the
//! floor frame F through the odometry pose), or the running task's fixture — never leading
//! the measured hand by more than [`super::TARGET_LEAD_MAX`], and never toward the user's body
//! or the chair past the protection's stop distance.

use super::{Controller, Estimate, TARGET_LEAD_MAX, UserCommand};
use crate::messages::Mode;
use edan_control::task::{self, PlatformCmd, turn_axis_toward};
use edan_control::{HandSpec, TaskInput, integrate_target};
use edan_hw::{ARM_DOF, GraspCommand, GraspState, SensorFrame};
use edan_model::{forward_kinematics, update_frame_placement};
use nalgebra::{Matrix3, Rotation3, Vector3, Vector6};

/// What the target stage hands on to the platform stage.
#[derive(Clone, Copy, Debug)]
pub struct TargetOutput {
    /// The running task's platform command (`Stop` outside a task).
    pub platform: PlatformCmd,
    /// The running task's boundaries `[x_min, r_x, y_min, y_max]` in W, if its state sets them.
    pub boundaries: Option<[f64; 4]>,
}

/// The target's rotation `target` (F) turned about its own z (the last joint's axis) by at
/// most `max_step` toward the roll at which the last joint, now at `q_last` with the hand at
/// `measured` (F), is at `goal`. The target's roll beyond the measured hand counts as already
/// turned, so a target leading the arm does not wind on past the goal.
fn roll_toward(target: &Matrix3<f64>, measured: &Matrix3<f64>, q_last: f64, goal: f64, max_step: f64) -> Matrix3<f64> {
    let rel = measured.transpose() * target;
    let ahead = rel[(1, 0)].atan2(rel[(0, 0)]);
    let step = (goal - (q_last + ahead)).clamp(-max_step, max_step);
    if !step.is_finite() {
        return *target;
    }
    target * Rotation3::from_axis_angle(&Vector3::z_axis(), step).matrix()
}

impl Controller {
    /// Keep the target within [`TARGET_LEAD_MAX`] of the measured hand position `p`.
    fn limit_lead(&mut self, p: &Vector3<f64>) {
        let d = self.target.x_ee_d.trans - p;
        let n = d.norm();
        if n > TARGET_LEAD_MAX {
            self.target.x_ee_d.trans = p + d * (TARGET_LEAD_MAX / n);
        }
    }

    /// Stage 3. Inputs: the sensor frame (the hand's grasp state), the estimate, the user's
    /// command. Updates the end-effector target in C and in F, and the hand command.
    pub(super) fn arm_target(&mut self, s: &SensorFrame, est: &Estimate, user: &UserCommand) -> TargetOutput {
        let tick = s.stamp.tick;
        let dt = self.hw.dt;
        let x_cf = &user.x_chair_in_floor;
        let twist = &user.manual.ee_twist;
        let mut out = TargetOutput { platform: PlatformCmd::Stop, boundaries: None };
        let before = self.target.x_ee_d;
        // The null-space posture is a task state's; every other mode has the elbow task alone.
        let posture = self.active_task.filter(|_| self.mode == Mode::Task).and_then(|i| self.tasks[i].posture());
        self.impedance.set_posture(posture, &s.arm.q, dt);
        if let Some(q_p) = self.impedance.posture() {
            // The elbow's target is the elbow of the posture's reference: the two null-space
            // tasks then agree, rather than the elbow held where the task began.
            forward_kinematics(&self.model, &mut self.posture_data, q_p);
            self.target.p_elbow_d = update_frame_placement(&self.model, &mut self.posture_data, self.elbow).trans;
        } else if self.mode == Mode::Task {
            self.target.p_elbow_d = self.elbow_home;
        }
        match self.mode {
            Mode::ManualArm => {
                integrate_target(&mut self.target.x_ee_d, twist, dt);
                self.limit_lead(&est.x_ee.trans);
            }
            Mode::WholeBody => {
                // Translation commanded in C's axes, integrated in the floor frame F, so the
                // hand keeps its place in the room while the chair moves under it.
                let v_f = x_cf.rot * Vector3::new(twist[0], twist[1], twist[2]);
                self.target_in_floor.trans += v_f * dt;
                let w = Vector6::new(0.0, 0.0, 0.0, twist[3], twist[4], twist[5]);
                let mut t_c = x_cf.inverse().mul(&self.target_in_floor);
                integrate_target(&mut t_c, &w, dt);
                self.target.x_ee_d = t_c;
                self.limit_lead(&est.x_ee.trans);
                self.target_in_floor = x_cf.mul(&self.target.x_ee_d);
            }
            Mode::Task => {
                if let Some(i) = self.active_task {
                    let grasp = match GraspState::from_u8(s.hand.state) {
                        Some(GraspState::Holding) => task::Grasp::Holding,
                        Some(GraspState::ClosedEmpty) => task::Grasp::ClosedEmpty,
                        _ => task::Grasp::Open,
                    };
                    let db = self.cfg.manual.deadband;
                    let axes = user.axes.map(|a| if a.abs() < db { 0.0 } else { a.clamp(-1.0, 1.0) });
                    let t = self.tasks[i].update(&TaskInput {
                        tick,
                        dt,
                        x_fc: x_cf,
                        p_hand: x_cf.act_point(&est.x_ee.trans),
                        axes,
                        grasp,
                        presses: self.head_switch_presses,
                        door: self.door_in_floor.as_ref(),
                        f_hand: x_cf.rot * Vector3::from(self.contact.last.hand_force),
                    });
                    self.target_in_floor.trans = t.target;
                    if t.unload && est.x_ee.rot.iter().all(|x| x.is_finite()) {
                        // The task gave up: the orientation is held as the hand is, not as
                        // the state led it (a lead of the orientation presses as one of the
                        // position does: a palm turned into the leaf it was pushing).
                        self.target.x_ee_d.rot = est.x_ee.rot;
                        self.target_in_floor.rot = x_cf.rot * est.x_ee.rot;
                    }
                    if t.orient == task::OrientSpec::Chair {
                        // Keep last tick's orientation relative to the chair (continuous at
                        // the state's entry, turning with the chair after it).
                        self.target_in_floor.rot = x_cf.rot * self.target.x_ee_d.rot;
                    }
                    if let Some((axis, angle)) = t.turn {
                        self.target_in_floor.rot =
                            Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), angle).matrix() * self.target_in_floor.rot;
                    }
                    if let Some((d, rate)) = t.hand_axis {
                        self.target_in_floor.rot = turn_axis_toward(&self.target_in_floor.rot, &d, rate * dt);
                    }
                    if let Some((goal, rate)) = self.tasks[i].wrist_roll() {
                        self.target_in_floor.rot =
                            roll_toward(&self.target_in_floor.rot, &(x_cf.rot * est.x_ee.rot), s.arm.q[ARM_DOF - 1], goal, rate * dt);
                    }
                    self.target.x_ee_d = x_cf.inverse().mul(&self.target_in_floor);
                    self.limit_lead(&est.x_ee.trans);
                    self.target_in_floor = x_cf.mul(&self.target.x_ee_d);
                    match t.hand {
                        HandSpec::Open => self.grasp_cmd = GraspCommand::Open as u8,
                        HandSpec::Close => self.grasp_cmd = GraspCommand::Close as u8,
                        HandSpec::Keep => {}
                    }
                    out = TargetOutput { platform: t.platform, boundaries: t.boundaries };
                }
            }
            // A contact stop holds the hand where it backed off to in the room, so the chair
            // braking on its ramp under it does not carry the arm on into the obstacle.
            Mode::Hold if self.contact_stop.is_some() => {
                self.target.x_ee_d = x_cf.inverse().mul(&self.target_in_floor);
                self.limit_lead(&est.x_ee.trans);
            }
            Mode::Hold | Mode::ManualBase | Mode::Following => {}
        }
        // The protection's barrier on the hand's target, whatever moved it (the user, a task,
        // the chair under a target held in the floor).
        if self.protection.limit_target(&before, &mut self.target.x_ee_d, dt) && matches!(self.mode, Mode::WholeBody | Mode::Task) {
            self.target_in_floor = x_cf.mul(&self.target.x_ee_d);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::roll_toward;
    use nalgebra::{Matrix3, Rotation3, Vector3};

    fn rz(a: f64) -> Matrix3<f64> {
        *Rotation3::from_axis_angle(&Vector3::z_axis(), a).matrix()
    }

    #[test]
    fn the_roll_turns_about_the_tool_axis_at_the_rate_to_the_goal_and_not_past_it() {
        // Any hand orientation: the roll is about the tool's own z, which stays put.
        let hand = *Rotation3::from_euler_angles(0.3, -1.1, 2.0).matrix();
        let (step, goal): (f64, f64) = (0.4e-3, -0.44);
        let (mut target, mut q): (Matrix3<f64>, f64) = (hand, 2.7);
        let mut ticks = 0;
        while (q - goal).abs() > 1e-9 && ticks < 20_000 {
            let next = roll_toward(&target, &(hand * rz(q - 2.7)), q, goal, step);
            let turned = (target.transpose() * next).column(2).into_owned();
            assert!((turned - Vector3::z()).norm() < 1e-12, "the tool axis moved");
            target = next;
            // An arm that lags: the last joint follows the target's roll by half each tick.
            let ahead = {
                let rel = (hand * rz(q - 2.7)).transpose() * target;
                rel[(1, 0)].atan2(rel[(0, 0)])
            };
            assert!(ahead.abs() <= step * 2.0 + 1e-12, "the target leads by at most a step or two: {ahead}");
            q += 0.5 * ahead;
            ticks += 1;
            if ticks == 1 {
                assert!((ahead + step).abs() < 1e-12, "one step of the rate toward the goal: {ahead}");
            }
        }
        assert!((q - goal).abs() < 1e-6, "reached: {q}");
        assert!(ticks > ((2.7 - goal) / step) as usize, "no faster than the rate: {ticks}");
        // At the goal, the target stays.
        let at = roll_toward(&target, &(hand * rz(goal - 2.7)), goal, goal, step);
        assert!((at - target).norm() < 1e-9);
        // A joint reading that is not a number leaves the target as it is.
        assert_eq!(roll_toward(&target, &hand, f64::NAN, goal, step), target);
    }
}
