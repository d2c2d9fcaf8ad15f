//! A run's metrics, computed tick by tick from the robot state and (in simulation) the
//! ground truth: the same code for `edan sim run` and for `edan report` on a recording.

use edan_hw::GroundTruth;
use edan_model::wrap_angle;
use edan_runtime::RobotState;
use std::collections::BTreeMap;

/// Accumulators.
#[derive(Clone, Debug, Default)]
pub struct Metrics {
    ticks: u64,
    dt: f64,
    start: Option<[f64; 3]>,
    start_ee: Option<[f64; 3]>,
    start_ee_c: Option<[f64; 3]>,
    last: Option<GroundTruth>,
    path: f64,
    sq_v: f64,
    sq_w: f64,
    n_v: u64,
    peak_tau_b: f64,
    peak_tau_ext: f64,
    min_user: f64,
    max_h1: f64,
    max_contact: f64,
    state: RobotState,
    odo_err_max: f64,
    max_frame_contact: f64,
    max_door_contact: f64,
    /// The last `DOOR_WINDOW` ticks of contact force with the leaf, of the hand and of the
    /// rest of the robot, and the peaks of their means.
    door_window: [[f64; 2]; DOOR_WINDOW],
    max_door_contact_avg: [f64; 2],
    max_hand_force: f64,
    max_hand_torque: f64,
    task_start: Option<u64>,
    task_end: Option<u64>,
    door_max: f64,
    /// The leaf's angle when the task ended, and how far it has moved from there since, rad.
    door_after_end: Option<(f64, f64)>,
    /// First tick a fault was injected (scenario runs with `[[fault]]`).
    pub injected_at: Option<u64>,
    /// Tracking (the velocity RMS metrics) is measured from this tick on (a scenario's
    /// `measure_from`: after the warm-up from rest).
    pub tracking_from: u64,
    fault_at: Option<(u64, [f64; 3])>,
    moving_after_fault: Option<u64>,
    hand_drift_after_fault: f64,
    /// Ground truth of the seated person: smallest arm–user distance, largest arm–user and
    /// arm–chair contact forces (`None` until a tick carried them: old recordings do not).
    user_truth: Option<[f64; 3]>,
    /// The free modes' contact bound of the run's configuration (`control.contact.force`, N):
    /// the stop's latency is measured from the first tick the ground-truth robot–world force
    /// exceeds it.
    pub contact_bound: f64,
    /// That first tick, and the first contact stop (its tick and joint + 1).
    first_over_bound: Option<u64>,
    contact_stop: Option<(u64, u8)>,
    /// The ground-truth robot–world force at the first contact stop, N.
    contact_stop_force: Option<f64>,
}

/// Ticks of the window over which the robot–leaf contact force is also averaged (10 ms at
/// 1 kHz, what a force sensor of 100 Hz bandwidth reads): the contact solver resolves an
/// impact in one or two ticks as a short, high force whose impulse the raw peak overstates.
const DOOR_WINDOW: usize = 10;

impl Metrics {
    /// Every metric's name (what scenarios' `expect` may name).
    pub const NAMES: [&'static str; 45] = [
        "duration_s",
        "chair_travel_m",
        "chair_path_m",
        "odometry_error_m",
        "odometry_error_max_m",
        "odometry_drift_per_m",
        "heading_error_rad",
        "velocity_rms_forward",
        "velocity_rms_angular",
        "final_speed",
        "peak_platform_force_n",
        "peak_external_torque_nm",
        "min_user_distance_m",
        "max_h1_m",
        "max_contact_force_n",
        "hand_travel_m",
        "hand_travel_in_chair_m",
        "head_switch_presses",
        "fault",
        "task_success",
        "task_time_s",
        "door_angle_max_rad",
        "door_angle_final_rad",
        "door_latched_final",
        "chair_final_x_m",
        "chair_past_door_m",
        "max_frame_contact_force_n",
        "max_door_contact_force_n",
        "max_hand_leaf_force_10ms_n",
        "max_body_leaf_force_10ms_n",
        "max_hand_force_n",
        "max_hand_torque_nm",
        "fault_first_s",
        "fault_latency_ticks",
        "stop_after_fault_s",
        "hand_drift_after_fault_m",
        "min_arm_user_distance_m",
        "max_user_contact_force_n",
        "max_chair_contact_force_n",
        "final_world_force_n",
        "contact_stop_joint",
        "contact_stop_time_s",
        "contact_stop_latency_s",
        "contact_stop_force_n",
        "door_moved_after_task_end_rad",
    ];

    /// Empty.
    pub fn new() -> Metrics {
        Metrics { min_user: f64::INFINITY, contact_bound: f64::INFINITY, ..Default::default() }
    }

    /// Odometry error in the start frame: (position error, heading error).
    fn odo_error(&self, s: &RobotState, g: &GroundTruth) -> (f64, f64) {
        let x0 = self.start.unwrap_or(g.chair);
        let (sn, cs) = x0[2].sin_cos();
        let (dx, dy) = (g.chair[0] - x0[0], g.chair[1] - x0[1]);
        let (tx, ty) = (cs * dx + sn * dy, -sn * dx + cs * dy);
        ((s.chair_pose[0] - tx).hypot(s.chair_pose[1] - ty), wrap_angle(s.chair_pose[2] - (g.chair[2] - x0[2])).abs())
    }

    /// One tick.
    pub fn update(&mut self, s: &RobotState, g: Option<&GroundTruth>, dt: f64) {
        self.ticks += 1;
        self.dt = dt;
        self.state = *s;
        if self.start_ee_c.is_none() {
            self.start_ee_c = Some([s.ee_pose[0], s.ee_pose[1], s.ee_pose[2]]);
        }
        self.peak_tau_b = self.peak_tau_b.max(s.tau_b[0].abs());
        self.peak_tau_ext = self.peak_tau_ext.max(s.tau_ext.iter().fold(0.0, |m: f64, t| m.max(t.abs())));
        self.min_user = self.min_user.min(s.user_distance);
        self.max_h1 = self.max_h1.max(s.h[0]);
        if s.task != 0 && self.task_start.is_none() {
            self.task_start = Some(self.ticks);
        }
        if s.task != 0 && s.task_outcome != 0 && self.task_end.is_none() {
            self.task_end = Some(self.ticks);
        }
        let k = self.ticks - 1;
        if s.contact_stop != 0 && self.contact_stop.is_none() {
            self.contact_stop = Some((k, s.contact_stop));
        }
        if s.fault != 0 && self.fault_at.is_none() {
            self.fault_at = Some((k, [s.ee_pose[0], s.ee_pose[1], s.ee_pose[2]]));
        }
        if let Some((_, e0)) = self.fault_at {
            let d = ((s.ee_pose[0] - e0[0]).powi(2) + (s.ee_pose[1] - e0[1]).powi(2) + (s.ee_pose[2] - e0[2]).powi(2)).sqrt();
            self.hand_drift_after_fault = self.hand_drift_after_fault.max(d);
            if let Some(g) = g {
                if g.chair_eta[0].abs() > 0.02 || g.chair_eta[1].abs() > 0.05 {
                    self.moving_after_fault = Some(k);
                }
            }
        }
        if let Some(g) = g {
            self.door_max = self.door_max.max(g.door_angle);
            if self.task_end.is_some() {
                let (at_end, moved) = self.door_after_end.get_or_insert((g.door_angle, 0.0));
                *moved = moved.max((g.door_angle - *at_end).abs());
            }
            if self.start.is_none() {
                self.start = Some(g.chair);
                self.start_ee = Some(g.ee);
            }
            if let Some(l) = &self.last {
                self.path += (g.chair[0] - l.chair[0]).hypot(g.chair[1] - l.chair[1]);
            }
            if k >= self.tracking_from && (s.eta_cmd[0] != 0.0 || s.eta_cmd[1] != 0.0) {
                self.sq_v += (s.eta_cmd[0] - g.chair_eta[0]).powi(2);
                self.sq_w += (s.eta_cmd[1] - g.chair_eta[1]).powi(2);
                self.n_v += 1;
            }
            self.max_contact = self.max_contact.max(g.contact_force);
            if self.contact_stop.is_some_and(|(t, _)| t == k) {
                self.contact_stop_force = Some(g.contact_force);
            }
            if g.contact_force > self.contact_bound && self.first_over_bound.is_none() {
                self.first_over_bound = Some(k);
            }
            self.max_frame_contact = self.max_frame_contact.max(g.contact_force - g.door_contact_force);
            self.max_door_contact = self.max_door_contact.max(g.door_contact_force);
            let slot = (k as usize) % DOOR_WINDOW;
            self.door_window[slot] = [g.hand_door_contact_force, g.door_contact_force - g.hand_door_contact_force];
            for (i, peak) in self.max_door_contact_avg.iter_mut().enumerate() {
                let mean = self.door_window.iter().map(|w| w[i]).sum::<f64>() / DOOR_WINDOW as f64;
                *peak = peak.max(mean);
            }
            self.max_hand_force = self.max_hand_force.max(g.hand_force);
            if !g.hand_torque.is_nan() {
                self.max_hand_torque = self.max_hand_torque.max(g.hand_torque);
            }
            if !g.user_distance.is_nan() {
                let t = self.user_truth.get_or_insert([f64::INFINITY, 0.0, 0.0]);
                *t = [t[0].min(g.user_distance), t[1].max(g.user_contact_force), t[2].max(g.chair_contact_force)];
            }
            self.odo_err_max = self.odo_err_max.max(self.odo_error(s, g).0);
            self.last = Some(*g);
        }
    }

    /// The metrics by name (NaN where a metric cannot be computed, such as ground-truth
    /// metrics of a hardware run).
    pub fn finish(&self) -> BTreeMap<String, f64> {
        let mut m = BTreeMap::new();
        let nan = f64::NAN;
        let s = &self.state;
        m.insert("duration_s".into(), self.ticks as f64 * self.dt);
        let (travel, odo, head, speed, hand) = match (&self.last, self.start, self.start_ee) {
            (Some(g), Some(x0), Some(e0)) => {
                let (e, h) = self.odo_error(s, g);
                let hand = ((g.ee[0] - e0[0]).powi(2) + (g.ee[1] - e0[1]).powi(2) + (g.ee[2] - e0[2]).powi(2)).sqrt();
                ((g.chair[0] - x0[0]).hypot(g.chair[1] - x0[1]), e, h, g.chair_eta[0].abs(), hand)
            }
            _ => (nan, nan, nan, nan, nan),
        };
        m.insert("chair_travel_m".into(), travel);
        m.insert("chair_path_m".into(), if self.last.is_some() { self.path } else { nan });
        m.insert("odometry_error_m".into(), odo);
        m.insert("odometry_error_max_m".into(), if self.last.is_some() { self.odo_err_max } else { nan });
        m.insert("odometry_drift_per_m".into(), if self.path > 0.05 { odo / self.path } else { nan });
        m.insert("heading_error_rad".into(), head);
        let rms = |sq: f64| if self.n_v > 0 { (sq / self.n_v as f64).sqrt() } else { nan };
        m.insert("velocity_rms_forward".into(), rms(self.sq_v));
        m.insert("velocity_rms_angular".into(), rms(self.sq_w));
        m.insert("final_speed".into(), speed);
        m.insert("peak_platform_force_n".into(), self.peak_tau_b);
        m.insert("peak_external_torque_nm".into(), self.peak_tau_ext);
        m.insert("min_user_distance_m".into(), if self.min_user.is_finite() { self.min_user } else { nan });
        m.insert("max_h1_m".into(), self.max_h1);
        m.insert("max_contact_force_n".into(), if self.last.is_some() { self.max_contact } else { nan });
        m.insert("hand_travel_m".into(), hand);
        let e0 = self.start_ee_c.unwrap_or([nan; 3]);
        let hc = ((s.ee_pose[0] - e0[0]).powi(2) + (s.ee_pose[1] - e0[1]).powi(2) + (s.ee_pose[2] - e0[2]).powi(2)).sqrt();
        m.insert("hand_travel_in_chair_m".into(), hc);
        m.insert("head_switch_presses".into(), s.head_switch_presses as f64);
        m.insert("fault".into(), s.fault as f64);
        m.insert("task_success".into(), if s.task != 0 && s.task_outcome == 1 { 1.0 } else { 0.0 });
        let task_time = match (self.task_start, self.task_end) {
            (Some(a), Some(b)) => (b - a) as f64 * self.dt,
            _ => nan,
        };
        m.insert("task_time_s".into(), task_time);
        let (door_final, latched, x) = match &self.last {
            Some(g) => (g.door_angle, g.latched as f64, g.chair[0]),
            None => (nan, nan, nan),
        };
        m.insert("door_angle_max_rad".into(), if self.last.is_some() { self.door_max } else { nan });
        m.insert("door_angle_final_rad".into(), door_final);
        m.insert("door_moved_after_task_end_rad".into(), self.door_after_end.map_or(nan, |d| d.1));
        m.insert("door_latched_final".into(), latched);
        m.insert("chair_final_x_m".into(), x);
        let gt = |v: f64| if self.last.is_some() { v } else { nan };
        m.insert("chair_past_door_m".into(), self.last.map(|g| g.chair_past_door).unwrap_or(nan));
        m.insert("max_frame_contact_force_n".into(), gt(self.max_frame_contact));
        m.insert("max_door_contact_force_n".into(), gt(self.max_door_contact));
        m.insert("max_hand_leaf_force_10ms_n".into(), gt(self.max_door_contact_avg[0]));
        m.insert("max_body_leaf_force_10ms_n".into(), gt(self.max_door_contact_avg[1]));
        m.insert("max_hand_force_n".into(), gt(self.max_hand_force));
        m.insert("max_hand_torque_nm".into(), gt(self.max_hand_torque));
        // Faults: when the first latched, how many ticks after the first injected one, how
        // long the chair (ground truth) still moved after it, how far the hand drifted in C.
        let (fault_s, latency, stop, drift) = match self.fault_at {
            Some((k, _)) => (
                k as f64 * self.dt,
                self.injected_at.map_or(nan, |i| k as f64 - i as f64),
                gt(self.moving_after_fault.map_or(0.0, |m| (m - k) as f64 * self.dt)),
                self.hand_drift_after_fault,
            ),
            None => (nan, nan, nan, nan),
        };
        m.insert("fault_first_s".into(), fault_s);
        m.insert("fault_latency_ticks".into(), latency);
        m.insert("stop_after_fault_s".into(), stop);
        m.insert("hand_drift_after_fault_m".into(), drift);
        // The person in the seat (ground truth; NaN with nobody in it or in old recordings).
        let t = self.user_truth.unwrap_or([nan; 3]);
        m.insert("min_arm_user_distance_m".into(), if t[0].is_finite() { t[0] } else { nan });
        m.insert("max_user_contact_force_n".into(), if t[0].is_finite() { t[1] } else { nan });
        m.insert("max_chair_contact_force_n".into(), t[2]);
        // What the robot still presses on or holds at the end (contacts with the world and the
        // grasp's force): zero once a task has let go and backed off.
        m.insert("final_world_force_n".into(), self.last.map_or(nan, |g| g.contact_force + g.hand_force));
        // The unexpected-contact stop: which joint, when, and how long after the ground-truth
        // robot–world force first exceeded the configuration's bound (NaN without both).
        m.insert("contact_stop_joint".into(), self.contact_stop.map_or(0.0, |(_, j)| j as f64));
        m.insert("contact_stop_time_s".into(), self.contact_stop.map_or(nan, |(k, _)| k as f64 * self.dt));
        let latency = match (self.first_over_bound, self.contact_stop) {
            (Some(a), Some((b, _))) if b >= a => (b - a) as f64 * self.dt,
            _ => nan,
        };
        m.insert("contact_stop_latency_s".into(), latency);
        m.insert("contact_stop_force_n".into(), self.contact_stop_force.unwrap_or(nan));
        m
    }
}
