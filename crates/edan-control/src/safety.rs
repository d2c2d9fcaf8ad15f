//! The safety layer between control and actuation.
//!
//! [`SafetyFilter`]: a small QP solved with clarabel every tick that minimally modifies the
//! commanded platform velocity `η_d` so that velocity and acceleration limits hold and the
//! chair stops before the end-effector comes closer to the user than a threshold (the
//! paper's safety check on `η_d1`, Sec. IV-C), as a control-barrier constraint
//! `ḋ ≥ −γ (d − d_min)` on the user–hand distance `d` while the hand is held in the world
//! (the distance from the protection's body model with its witness normal, or to a seat point).
//! [`Supervisor`]: turns non-finite values, out-of-range readings, stale inputs, torque-limit
//! violations and solver failures into a latched safe state with a reason.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use serde::Deserialize;

/// Limits of the safety filter.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SafetyConfig {
    /// |η| limits (m/s, rad/s).
    pub eta_max: [f64; 2],
    /// |η̇| limits (m/s², rad/s²).
    pub accel_max: [f64; 2],
    /// Distance between the hand and the user below which the chair stops while the hand is
    /// held in the world, m: with the protection, between the hand's volumes and the user's
    /// body (typical 0.1–0.2); without it, the hand's horizontal distance to the seat point
    /// (typical 0.25–0.4).
    pub user_distance_min: f64,
    /// Barrier rate γ, 1/s (how fast the distance margin may be used up). Keep
    /// `γ · eta_max[0] ≤ accel_max[0]`, or the stop needs more deceleration than allowed.
    pub gamma: f64,
}

/// Why the filter's answer differs from its input, or why it failed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FilterOutcome {
    /// The command passed unchanged (within 1e-5).
    Unchanged,
    /// The command was modified to satisfy the constraints.
    Modified,
    /// The QP did not solve: the output is a stop.
    Failed,
}

/// The QP safety filter: `min ½‖η − η_d‖²` subject to the limits and the user barrier.
pub struct SafetyFilter {
    /// Limits.
    pub cfg: SafetyConfig,
    solver: DefaultSolver<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
    a_vals: Vec<f64>,
    /// Last output.
    pub eta: [f64; 2],
    /// Always solve with clarabel, even when the closed form applies (for tests comparing
    /// the two).
    pub always_solve: bool,
    /// Number of clarabel solves so far (the barrier bound; each allocates once, in
    /// clarabel's timers).
    pub solves: u64,
}

const ROWS: usize = 9;

impl SafetyFilter {
    /// Build the solver once (the only allocation); per tick only data is updated.
    pub fn new(cfg: SafetyConfig) -> crate::Result<SafetyFilter> {
        // P = I (upper triangle, CSC).
        let p = CscMatrix::new(2, 2, vec![0, 1, 2], vec![0, 1], vec![1.0, 1.0]);
        // A (9×2), rows: ±η0 ≤ max, ±η1 ≤ max, ±(η0 − prev) ≤ a dt, ±(η1 − prev) ≤ a dt,
        // barrier a0 η0 + a1 η1 ≤ γ(d − d_min). Column-major, the barrier row in both columns.
        let a = Self::a_matrix([0.0, 0.0]);
        let settings: DefaultSettings<f64> = DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .max_iter(50)
            .tol_gap_abs(1e-10)
            .tol_gap_rel(1e-10)
            .tol_feas(1e-10)
            .build()
            .map_err(|e| crate::Error::Safety { what: format!("{e:?}") })?;
        let solver = DefaultSolver::new(&p, &[0.0, 0.0], &a, &[1.0; ROWS], &[SupportedConeT::NonnegativeConeT(ROWS)], settings)
            .map_err(|e| crate::Error::Safety { what: format!("clarabel setup: {e}") })?;
        Ok(SafetyFilter {
            cfg,
            solver,
            q: vec![0.0; 2],
            b: vec![0.0; ROWS],
            a_vals: a.nzval.clone(),
            eta: [0.0; 2],
            always_solve: false,
            solves: 0,
        })
    }

    fn a_matrix(barrier: [f64; 2]) -> CscMatrix<f64> {
        // column 0: rows 0 (+1), 1 (−1), 4 (+1), 5 (−1), 8 (barrier0)
        // column 1: rows 2 (+1), 3 (−1), 6 (+1), 7 (−1), 8 (barrier1)
        CscMatrix::new(
            ROWS,
            2,
            vec![0, 5, 10],
            vec![0, 1, 4, 5, 8, 2, 3, 6, 7, 8],
            vec![1.0, -1.0, 1.0, -1.0, barrier[0], 1.0, -1.0, 1.0, -1.0, barrier[1]],
        )
    }

    /// Filter `eta_d` given the last commanded `eta_prev`, the hand position `p_hand` and the
    /// user position `p_user` in the chair frame C (x, y), and whether the hand is held in
    /// the world (then the chair's motion moves the user relative to the hand): the barrier
    /// on the horizontal distance between the two points (the paper's check).
    pub fn filter(
        &mut self,
        eta_d: [f64; 2],
        eta_prev: [f64; 2],
        p_hand: [f64; 2],
        p_user: [f64; 2],
        hand_held_in_world: bool,
        dt: f64,
    ) -> ([f64; 2], FilterOutcome) {
        let (dx, dy) = (p_hand[0] - p_user[0], p_hand[1] - p_user[1]);
        let d = dx.hypot(dy).max(1e-9);
        self.filter_distance(eta_d, eta_prev, p_hand, d, [dx / d, dy / d], hand_held_in_world, dt)
    }

    /// [`Self::filter`] on a distance `d` between the hand and the user's body whose gradient
    /// with respect to the hand's position (in C, x and y) is `n`, with the witness point on
    /// the hand at `p_hand`.
    #[allow(clippy::too_many_arguments)]
    pub fn filter_distance(
        &mut self,
        eta_d: [f64; 2],
        eta_prev: [f64; 2],
        p_hand: [f64; 2],
        d: f64,
        n: [f64; 2],
        hand_held_in_world: bool,
        dt: f64,
    ) -> ([f64; 2], FilterOutcome) {
        let c = self.cfg;
        let inputs_ok = eta_d.iter().chain(&eta_prev).chain(&p_hand).chain(&n).all(|x| x.is_finite()) && !d.is_nan() && dt > 0.0;
        if !inputs_ok {
            self.eta = [0.0; 2];
            return (self.eta, FilterOutcome::Failed);
        }
        // Barrier on d; with the hand fixed in the world the hand moves in C at
        // −(v x̂ + ω ẑ × p): ḋ = n·ṗ = a·η, a = (−n_x, n_x p_y − n_y p_x).
        let (nx, ny) = (n[0], n[1]);
        let held = hand_held_in_world && d.is_finite();
        let (a0, a1) = if held { (-nx, nx * p_hand[1] - ny * p_hand[0]) } else { (0.0, 0.0) };
        // −ḋ ≤ γ (d − d_min)  ⇔  −a·η ≤ γ (d − d_min)
        self.a_vals[4] = -a0;
        self.a_vals[9] = -a1;
        let margin = if held { c.gamma * (d - c.user_distance_min) } else { 1e3 };
        let b = [
            c.eta_max[0],
            c.eta_max[0],
            c.eta_max[1],
            c.eta_max[1],
            eta_prev[0] + c.accel_max[0] * dt,
            -(eta_prev[0] - c.accel_max[0] * dt),
            eta_prev[1] + c.accel_max[1] * dt,
            -(eta_prev[1] - c.accel_max[1] * dt),
            margin,
        ];
        // Fast path: a command that already satisfies every constraint passes without a
        // solve (clarabel's solve allocates once, in its timers' reset; see the issue notes).
        let rows = [eta_d[0], -eta_d[0], eta_d[1], -eta_d[1], eta_d[0], -eta_d[0], eta_d[1], -eta_d[1], -a0 * eta_d[0] - a1 * eta_d[1]];
        if !self.always_solve && rows.iter().zip(&b).all(|(lhs, rhs)| *lhs <= *rhs) {
            self.eta = eta_d;
            return (eta_d, FilterOutcome::Unchanged);
        }
        // Closed form: with P = I, the QP restricted to the box rows (velocity and rate
        // limits) is solved by clamping each axis to the intersection of its intervals. If
        // that point also satisfies the barrier row, it is the optimum of the full QP (a
        // feasible minimizer of a relaxation). Clarabel is needed only when the barrier binds.
        let lo = [(-b[1]).max(-b[5]), (-b[3]).max(-b[7])];
        let hi = [b[0].min(b[4]), b[2].min(b[6])];
        if !self.always_solve && lo[0] <= hi[0] && lo[1] <= hi[1] {
            let x = [eta_d[0].clamp(lo[0], hi[0]), eta_d[1].clamp(lo[1], hi[1])];
            if -a0 * x[0] - a1 * x[1] <= b[8] {
                self.eta = x;
                let changed = (x[0] - eta_d[0]).abs() > 1e-5 || (x[1] - eta_d[1]).abs() > 1e-5;
                return (x, if changed { FilterOutcome::Modified } else { FilterOutcome::Unchanged });
            }
        }
        self.b.copy_from_slice(&b);
        self.q[0] = -eta_d[0];
        self.q[1] = -eta_d[1];
        let ok =
            self.solver.update_q(&self.q).is_ok() && self.solver.update_b(&self.b).is_ok() && self.solver.update_A(&self.a_vals).is_ok();
        if !ok {
            self.eta = [0.0; 2];
            return (self.eta, FilterOutcome::Failed);
        }
        self.solver.solve();
        self.solves += 1;
        let x = &self.solver.solution.x;
        let solved =
            matches!(self.solver.solution.status, SolverStatus::Solved | SolverStatus::AlmostSolved) && x.iter().all(|v| v.is_finite());
        if !solved {
            // Never an unchecked command: stop, within the deceleration limit.
            self.eta = [0.0; 2];
            return (self.eta, FilterOutcome::Failed);
        }
        let out = [x[0], x[1]];
        self.eta = out;
        let changed = (out[0] - eta_d[0]).abs() > 1e-5 || (out[1] - eta_d[1]).abs() > 1e-5;
        (out, if changed { FilterOutcome::Modified } else { FilterOutcome::Unchanged })
    }
}

/// Why the robot is in its safe state.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FaultReason {
    /// A non-finite value from the named source.
    NonFinite(Source),
    /// A reading outside its physical range.
    OutOfRange(Source),
    /// No fresh data for longer than allowed.
    Stale(Source),
    /// A commanded torque beyond the joint's limit.
    TorqueLimit,
    /// The safety QP did not solve.
    QpFailed,
    /// The control loop overran its deadline too many times in a row (wall-clock mode).
    Overrun,
    /// The chair does not follow its command (an analog output stuck, a runaway or blocked
    /// chair): measured η left the band around the commanded η for too long.
    Tracking,
}

/// Where a fault came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Source {
    /// Arm joint angles/velocities.
    ArmState,
    /// Joint torque sensors.
    TorqueSensors,
    /// Wheel encoders.
    Encoders,
    /// The 3D input device.
    Input,
    /// The controller's own output.
    Command,
    /// The sensor stream as a whole (no new frame: a crashed or hung driver).
    Sensors,
}

/// The supervisor's limits.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SupervisorConfig {
    /// Largest plausible joint speed, rad/s.
    pub dq_max: f64,
    /// Largest plausible sensed torque, N·m.
    pub tau_sensed_max: f64,
    /// Ticks without a new input frame before the input counts as stale.
    pub input_timeout_ticks: u64,
    /// Per-joint torque limits, N·m.
    pub tau_max: [f64; 8],
    /// Largest plausible drive-wheel speed, rad/s (an encoder that jumps reads faster).
    pub wheel_rate_max: f64,
    /// Commanded drive-wheel speed beyond which that wheel must turn, rad/s (each wheel on its
    /// own: creeping forward while turning, the inner wheel stands still).
    pub moving_wheel_rate: f64,
    /// Ticks a wheel's count may stay unchanged while its command says turn.
    pub encoder_stuck_ticks: u64,
    /// Band on |η − η_cmd| (m/s, rad/s) the chair must stay within...
    pub tracking_band: [f64; 2],
    /// ...except for this many ticks in a row.
    pub tracking_ticks: u64,
    /// Ticks without a new sensor frame before the sensors count as stale.
    pub sensor_timeout_ticks: u64,
}

/// One tick's platform signals for [`Supervisor::check_platform`].
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlatformCheck {
    /// Drive-wheel speeds from the encoders, rad/s.
    pub wheel_rates: [f64; 2],
    /// Whether each wheel's count changed since the last tick.
    pub counts_changed: [bool; 2],
    /// Each drive wheel's speed implied by last tick's commanded η, rad/s (wheel 1, 2).
    pub wheel_cmd_prev: [f64; 2],
    /// Measured η (forward m/s, angular rad/s).
    pub eta: [f64; 2],
    /// The η the chair was commanded last tick (zero while stopped).
    pub eta_cmd_prev: [f64; 2],
}

/// The latched supervisor: `Ok` until a fault, then the safe state until `reset`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Supervisor {
    /// Limits.
    pub cfg: SupervisorConfig,
    /// `None` while running normally; the first fault's reason once latched.
    pub fault: Option<FaultReason>,
    /// Tick of the fault.
    pub fault_tick: u64,
    stuck: [u64; 2],
    off_track: u64,
    off_err: [f64; 2],
    stale: u64,
    last_sensor_tick: Option<u64>,
}

impl Supervisor {
    /// A supervisor with no fault.
    pub fn new(cfg: SupervisorConfig) -> Self {
        Supervisor { cfg, fault: None, fault_tick: 0, stuck: [0; 2], off_track: 0, off_err: [0.0; 2], stale: 0, last_sensor_tick: None }
    }

    fn latch(&mut self, r: FaultReason, tick: u64) {
        if self.fault.is_none() {
            self.fault = Some(r);
            self.fault_tick = tick;
        }
    }

    /// Check one tick's measurements and the command about to be sent. Returns true when
    /// the command may go out; false means: stop the chair (analog neutral) and hold the arm
    /// in gravity-compensated impedance (or brake), and report `fault`.
    pub fn check(
        &mut self,
        tick: u64,
        q: &[f64; 8],
        dq: &[f64; 8],
        tau_sensed: &[f64; 8],
        last_input_tick: u64,
        tau_cmd: &[f64; 8],
        eta_cmd: &[f64; 2],
    ) -> bool {
        let c = self.cfg;
        if !q.iter().chain(dq).all(|x| x.is_finite()) {
            self.latch(FaultReason::NonFinite(Source::ArmState), tick);
        } else if dq.iter().any(|x| x.abs() > c.dq_max) {
            self.latch(FaultReason::OutOfRange(Source::ArmState), tick);
        }
        if !tau_sensed.iter().all(|x| x.is_finite()) {
            self.latch(FaultReason::NonFinite(Source::TorqueSensors), tick);
        } else if tau_sensed.iter().any(|x| x.abs() > c.tau_sensed_max) {
            self.latch(FaultReason::OutOfRange(Source::TorqueSensors), tick);
        }
        if tick.saturating_sub(last_input_tick) > c.input_timeout_ticks {
            self.latch(FaultReason::Stale(Source::Input), tick);
        }
        if !tau_cmd.iter().chain(eta_cmd).all(|x| x.is_finite()) {
            self.latch(FaultReason::NonFinite(Source::Command), tick);
        } else if tau_cmd.iter().zip(&c.tau_max).any(|(t, m)| t.abs() > *m) {
            self.latch(FaultReason::TorqueLimit, tick);
        }
        self.fault.is_none()
    }

    /// Check that the sensor stream advances: `sensor_tick` is the stamp of the frame this
    /// tick read, `tick` the controller's own count. True while fresh.
    pub fn check_fresh(&mut self, tick: u64, sensor_tick: u64) -> bool {
        let fresh = self.last_sensor_tick.is_none_or(|l| sensor_tick > l);
        self.last_sensor_tick = Some(self.last_sensor_tick.map_or(sensor_tick, |l| l.max(sensor_tick)));
        self.stale = if fresh { 0 } else { self.stale + 1 };
        if self.stale > self.cfg.sensor_timeout_ticks {
            self.latch(FaultReason::Stale(Source::Sensors), tick);
        }
        self.stale == 0
    }

    /// Check the chair's encoders against physics and the chair against its command:
    /// implausible wheel speeds (a jump), a count that does not change while the command
    /// says that wheel turns (a stuck encoder), η outside the band around the command (stuck output,
    /// runaway). Returns true while no fault is latched.
    pub fn check_platform(&mut self, tick: u64, p: &PlatformCheck) -> bool {
        let c = self.cfg;
        if !p.wheel_rates.iter().all(|w| w.is_finite()) {
            self.latch(FaultReason::NonFinite(Source::Encoders), tick);
        } else if p.wheel_rates.iter().any(|w| w.abs() > c.wheel_rate_max) {
            self.latch(FaultReason::OutOfRange(Source::Encoders), tick);
        }
        for w in 0..2 {
            let moving = p.wheel_cmd_prev[w].abs() > c.moving_wheel_rate;
            self.stuck[w] = if moving && !p.counts_changed[w] { self.stuck[w] + 1 } else { 0 };
            if self.stuck[w] > c.encoder_stuck_ticks {
                self.latch(FaultReason::Stale(Source::Encoders), tick);
            }
        }
        // Off the band and not converging: a chair braking or accelerating toward its command
        // on the power module's ramps closes the error steadily (the count restarts each time
        // it has shrunk by a fifth of the band); a stuck output or a blocked chair does not.
        let err = [(p.eta[0] - p.eta_cmd_prev[0]).abs(), (p.eta[1] - p.eta_cmd_prev[1]).abs()];
        let off = (0..2).any(|k| err[k] > c.tracking_band[k]);
        if !off {
            self.off_track = 0;
        } else if self.off_track == 0 || (0..2).any(|k| err[k] < self.off_err[k] - 0.2 * c.tracking_band[k]) {
            self.off_track = 1;
            self.off_err = err;
        } else {
            self.off_track += 1;
        }
        if self.off_track > c.tracking_ticks {
            self.latch(FaultReason::Tracking, tick);
        }
        self.fault.is_none()
    }

    /// Report a failed safety QP.
    pub fn qp_failed(&mut self, tick: u64) {
        self.latch(FaultReason::QpFailed, tick);
    }

    /// Report sustained deadline overruns of the loop.
    pub fn overrun(&mut self, tick: u64) {
        self.latch(FaultReason::Overrun, tick);
    }

    /// Recovery only on an explicit command.
    pub fn reset(&mut self) {
        self.fault = None;
        self.stuck = [0; 2];
        self.off_track = 0;
        self.stale = 0;
    }
}
