//! The composed whole-body controller: one tick from a sensor frame, the user's input and
//! the events taken at the tick boundary to a command frame and the robot state, in the
//! fixed order of DESIGN.md (estimate, mode manager, arm law, platform path, safety,
//! supervisor). A plain struct: no I/O, no clock (time is the tick), no allocation after
//! construction, so the daemon, the scenario runner and replay all run the same code.

use crate::messages::*;
use edan_control::task::{self, PlatformCmd, turn_axis_toward};
use edan_control::*;
use edan_hw::*;
use edan_model::platform::{Odometry, PlatformParams};
use edan_model::{Data, FrameIndex, Model, Se3, edan, forward_kinematics, update_frame_placement};
use edan_sim::scene::Scene;
use nalgebra::{Matrix3, Vector2, Vector3, Vector6};

/// What the controller must know about the hardware behind the frames (a driver describes
/// itself; the simulated backend derives it from its scene).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HardwareInfo {
    /// Wheel encoders.
    pub encoders: EncoderConfig,
    /// Analog port voltages.
    pub analog_port: AnalogPortConfig,
    /// The chair's static input map (inverted for the velocity feed-forward).
    pub chair_map: AnalogMap,
    /// Control period, s.
    pub dt: f64,
}

impl HardwareInfo {
    /// The simulated hardware of `scene`.
    pub fn from_scene(scene: &Scene) -> HardwareInfo {
        let pm = &scene.power_module;
        HardwareInfo {
            encoders: scene.encoders,
            analog_port: scene.analog_port,
            chair_map: AnalogMap {
                deadband: pm.deadband,
                shaping_exponent: pm.shaping_exponent,
                max_forward: pm.max_forward,
                max_reverse: pm.max_reverse,
                max_turn: pm.max_turn,
                turn_at_max_speed: pm.turn_at_max_speed,
            },
            dt: scene.sim.dt,
        }
    }
}

/// Why an event was refused.
pub type Rejection = &'static str;

/// The largest distance the end-effector target may lead the measured hand, m: a held or
/// blocked hand does not wind up a target the arm would later jump to.
pub const TARGET_LEAD_MAX: f64 = 0.08;

/// Ticks of the wheel-velocity estimator's window.
pub const VELOCITY_WINDOW: usize = 20;

/// The whole-body controller of EDAN.
pub struct Controller {
    /// Configuration of the laws.
    pub cfg: ControlConfig,
    /// Hardware description.
    pub hw: HardwareInfo,
    model: Model,
    data: Data,
    ee: FrameIndex,
    elbow: FrameIndex,
    x_w: Se3,
    p_user: Vector3<f64>,
    dec: EncoderDecoder,
    est: WheelVelocity,
    odo: Odometry,
    law: WholeBodyImpedance,
    obs: MomentumObserver,
    follow: FollowingMap,
    adm: Admittance,
    vel: VelocityController,
    safety: SafetyFilter,
    sup: Supervisor,
    manual: ManualMode,
    head: Debouncer,
    mode: Mode,
    estop: bool,
    started: bool,
    target: ImpedanceTarget,
    target_f: Se3,
    last_input_tick: u64,
    grasp_cmd: u8,
    last_finite_tau: [f64; ARM_DOF],
    /// Last tick's wheel angles and counts (the supervisor's encoder checks).
    wheels_prev: Option<([f64; 2], [u32; 2])>,
    presses: u32,
    /// One run per configured task, built once (starting a task allocates nothing).
    runs: Vec<TaskRun>,
    active: Option<usize>,
    pending_door: Option<DoorDetection>,
    door_f: Option<DoorFrames>,
    /// The command of the last tick.
    pub command: CommandFrame,
    /// The state after the last tick.
    pub state: RobotState,
}

fn rot_z(th: f64) -> Matrix3<f64> {
    let (s, c) = th.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

fn pose6(x: &Se3) -> [f64; 6] {
    let r = edan_control::impedance::rotation_vector(&x.rot);
    [x.trans.x, x.trans.y, x.trans.z, r.x, r.y, r.z]
}

impl Controller {
    /// A controller for the arm `model` (root at C, see `edan::arm_options`), the laws'
    /// configuration and the hardware behind the frames. `head_debounce_ticks` filters the
    /// raw head switch.
    pub fn new(model: Model, cfg: ControlConfig, hw: HardwareInfo, head_debounce_ticks: u32) -> std::result::Result<Controller, String> {
        cfg.validate().map_err(|e| e.to_string())?;
        let frame = |name: &str| model.frame_id(name).map_err(|e| format!("the URDF has no frame `{name}`: {e}"));
        let (ee, elbow, w, user) =
            (frame(edan::FRAME_EE)?, frame(edan::FRAME_ELBOW)?, frame(edan::FRAME_ARM_BASE)?, frame(edan::FRAME_USER)?);
        if model.nv() != ARM_DOF {
            return Err(format!("the arm model has {} joints, the frames carry {ARM_DOF}", model.nv()));
        }
        let mut data = Data::new(&model);
        forward_kinematics(&model, &mut data, &[0.0; ARM_DOF]);
        let x_w = update_frame_placement(&model, &mut data, w);
        let p_user = update_frame_placement(&model, &mut data, user).trans;
        let params = PlatformParams::from_model(&model).map_err(|e| e.to_string())?;
        let law = WholeBodyImpedance::new(&model, cfg.impedance, ee, elbow);
        let obs = MomentumObserver::new(&model, cfg.following.observer_gain);
        let mut follow = FollowingMap::new(&model, ee, cfg.following.pinv_damping);
        follow.deadband = cfg.following.deadband;
        let safety = SafetyFilter::new(cfg.safety)?;
        Ok(Controller {
            cfg,
            hw,
            data,
            ee,
            elbow,
            x_w,
            p_user,
            dec: EncoderDecoder::new(hw.encoders),
            est: WheelVelocity::new(params, VELOCITY_WINDOW),
            odo: Odometry::new(params, [0.0; 3], [0.0; 2]),
            law,
            obs,
            follow,
            adm: Admittance::new(cfg.admittance),
            vel: VelocityController::new(cfg.velocity),
            safety,
            sup: Supervisor::new(cfg.supervisor),
            manual: ManualMode::new(cfg.manual),
            head: Debouncer::new(head_debounce_ticks.max(1)),
            mode: Mode::Hold,
            estop: false,
            started: false,
            target: ImpedanceTarget { x_ee_d: Se3::identity(), p_elbow_d: Vector3::zeros() },
            target_f: Se3::identity(),
            last_input_tick: 0,
            grasp_cmd: GraspCommand::Open as u8,
            last_finite_tau: [0.0; ARM_DOF],
            wheels_prev: None,
            presses: 0,
            runs: Vec::new(),
            active: None,
            pending_door: None,
            door_f: None,
            command: CommandFrame::default(),
            state: RobotState::default(),
            model,
        })
    }

    /// The shared-control tasks this controller can run (`TaskStart` with code i + 1 starts
    /// `tasks[i]`).
    pub fn with_tasks(mut self, tasks: &[TaskSpec]) -> Controller {
        self.runs = tasks.iter().map(|t| TaskRun::new(t.clone(), Vector3::zeros())).collect();
        self
    }

    /// Names of the configured tasks, in code order.
    pub fn task_names(&self) -> impl Iterator<Item = &str> {
        self.runs.iter().map(|r| r.spec.name.as_str())
    }

    /// The running task, if any.
    pub fn task(&self) -> Option<&TaskRun> {
        self.active.map(|i| &self.runs[i])
    }

    /// Whether the running task waits for a door detection (the executor then runs
    /// perception on the next depth image and hands the result over with [`Self::set_door`]).
    pub fn wants_door(&self) -> bool {
        self.mode == Mode::Task && self.active.is_some() && self.door_f.is_none() && self.pending_door.is_none()
    }

    /// A door detection in C, taken at the coming tick: the tick expresses it in F with the
    /// odometry pose and the task's door model.
    pub fn set_door(&mut self, det: &DoorDetection) {
        self.pending_door = Some(*det);
    }

    /// The arm model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Whether `e` would be accepted now (the daemon answers the CLI with this before the
    /// event enters a tick; the tick applies exactly the accepted events).
    pub fn validate(&self, e: &Event) -> std::result::Result<(), Rejection> {
        let latched = || {
            if self.estop {
                Err("the emergency stop is latched: `edan reset` releases it")
            } else if self.sup.fault.is_some() {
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
                if self.estop || self.sup.fault.is_some() {
                    Ok(())
                } else {
                    Err("nothing to reset: no emergency stop or fault is latched")
                }
            }
            Some(EventKind::TaskStart) => {
                if e.arg == 0 || e.arg as usize > self.runs.len() {
                    return Err("unknown task code (see `edan task --help` for the configured tasks)");
                }
                latched()
            }
            Some(EventKind::TaskCancel) => {
                if self.active.is_some() {
                    Ok(())
                } else {
                    Err("no task is running")
                }
            }
        }
    }

    fn hold_here(&mut self) {
        self.target.x_ee_d = update_frame_placement(&self.model, &mut self.data, self.ee);
        self.target.p_elbow_d = update_frame_placement(&self.model, &mut self.data, self.elbow).trans;
        let xi = self.odo.xi();
        self.target_f = Se3::new(rot_z(xi[2]), Vector3::new(xi[0], xi[1], 0.0)).mul(&self.target.x_ee_d);
        self.adm.reset();
        self.vel.reset();
    }

    fn enter(&mut self, mode: Mode) {
        self.mode = mode;
        match mode {
            Mode::ManualArm => self.manual.target = ManualTarget::ArmTranslation,
            Mode::ManualBase => self.manual.target = ManualTarget::Chair,
            Mode::WholeBody => self.manual.target = ManualTarget::ArmTranslation,
            Mode::Hold | Mode::Following | Mode::Task => {}
        }
        if mode != Mode::Task {
            self.active = None;
        }
        self.hold_here();
    }

    fn on_head_switch(&mut self) {
        self.presses = self.presses.wrapping_add(1);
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
                self.sup.reset();
                if arm_ok {
                    self.enter(Mode::Hold);
                }
            }
            Some(EventKind::Overrun) => {
                self.sup.overrun(self.state.stamp.tick + 1);
                if arm_ok {
                    self.enter(Mode::Hold);
                }
            }
            Some(EventKind::Grasp) => self.grasp_cmd = if e.arg != 0 { GraspCommand::Close as u8 } else { GraspCommand::Open as u8 },
            Some(EventKind::TaskStart) => {
                if arm_ok {
                    self.enter(Mode::Task);
                    let i = e.arg as usize - 1;
                    self.runs[i].restart();
                    self.active = Some(i);
                    self.door_f = None;
                    self.pending_door = None;
                }
            }
            Some(EventKind::TaskCancel) => {
                if arm_ok {
                    self.enter(Mode::Hold);
                }
            }
            _ => {}
        }
    }

    /// Keep the target within [`TARGET_LEAD_MAX`] of the measured hand position `p`.
    fn limit_lead(&mut self, p: &Vector3<f64>) {
        let d = self.target.x_ee_d.trans - p;
        let n = d.norm();
        if n > TARGET_LEAD_MAX {
            self.target.x_ee_d.trans = p + d * (TARGET_LEAD_MAX / n);
        }
    }

    /// One control tick. Returns the command to write.
    pub fn tick(&mut self, s: &SensorFrame, input: &InputFrame, events: &EventFrame) -> &CommandFrame {
        let tick = s.stamp.tick;
        let dt = self.hw.dt;
        // 1. Estimation: wheel angles → odometry (6) and velocity; arm kinematics.
        let phi = self.dec.update(s.encoders.counts);
        // An implausible jump (a failing encoder; the supervisor latches it below) is not
        // integrated: the casters' sub-stepped integration of a huge path would take
        // milliseconds (found by the controller's fuzz target).
        let rates = self.wheels_prev.map(|(p0, _)| [(phi[0] - p0[0]) / dt, (phi[1] - p0[1]) / dt]);
        let rate_max = self.cfg.supervisor.wheel_rate_max;
        if rates.is_some_and(|r| r.iter().any(|w| w.abs() > rate_max)) {
            self.odo.qb[5] = phi[0];
            self.odo.qb[6] = phi[1];
        } else {
            self.odo.update(phi[0], phi[1], dt); // the first call latches the angles
        }
        let eta = self.est.update(phi, dt);
        // The devices' own stamps (a hung driver repeats its last frame under a new frame stamp).
        let fresh = self.sup.check_fresh(tick, s.encoders.stamp.tick.min(s.arm.stamp.tick));
        if fresh {
            // Encoders against physics, the chair against its command (a frame repeated by a
            // hung driver is not a stuck encoder: the freshness check owns that case).
            if let (Some((_, c0)), Some(wheel_rates)) = (self.wheels_prev, rates) {
                let pc = PlatformCheck {
                    wheel_rates,
                    counts_changed: [s.encoders.counts[0] != c0[0], s.encoders.counts[1] != c0[1]],
                    wheel_cmd_prev: {
                        let w = self.odo.params.wheel_rates_from_eta(&Vector2::new(self.state.eta_cmd[0], self.state.eta_cmd[1]));
                        [w[0], w[1]]
                    },
                    eta,
                    eta_cmd_prev: self.state.eta_cmd,
                };
                self.sup.check_platform(tick, &pc);
            }
            self.wheels_prev = Some((phi, s.encoders.counts));
        }
        let (q, dq) = (&s.arm.q, &s.arm.dq);
        let arm_ok = q.iter().chain(dq).all(|x| x.is_finite());
        if arm_ok {
            forward_kinematics(&self.model, &mut self.data, q);
        }
        let x_ee = if arm_ok { update_frame_placement(&self.model, &mut self.data, self.ee) } else { self.target.x_ee_d };
        if !self.started {
            self.started = arm_ok;
            self.last_input_tick = tick;
            if arm_ok {
                self.hold_here();
            }
        }
        // 2. Inputs and events taken at this tick boundary.
        if let Some(Edge::Pressed) = self.head.update(s.head_switch.level != 0) {
            if !self.estop && self.sup.fault.is_none() {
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
        let axes = if valid && !self.estop && self.sup.fault.is_none() { input.axes } else { [0.0; 3] };
        let cmd = self.manual.update(axes);
        let xi = self.odo.xi();
        let x_cf = Se3::new(rot_z(xi[2]), Vector3::new(xi[0], xi[1], 0.0));
        if let (Some(det), Some(i)) = (self.pending_door.take(), self.active) {
            self.door_f = Some(det.transformed(&x_cf).frames(&self.runs[i].spec.door));
        }
        let mut task_platform = PlatformCmd::Stop;
        let mut task_bounds = None;
        // 3. Mode: the arm's target and the platform's reference.
        match self.mode {
            Mode::ManualArm => {
                integrate_target(&mut self.target.x_ee_d, &cmd.ee_twist, dt);
                self.limit_lead(&x_ee.trans);
            }
            Mode::WholeBody => {
                // Translation commanded in C's axes, integrated in the floor frame F, so the
                // hand keeps its place in the room while the chair moves under it.
                let v_f = x_cf.rot * Vector3::new(cmd.ee_twist[0], cmd.ee_twist[1], cmd.ee_twist[2]);
                self.target_f.trans += v_f * dt;
                let w = Vector6::new(0.0, 0.0, 0.0, cmd.ee_twist[3], cmd.ee_twist[4], cmd.ee_twist[5]);
                let mut t_c = x_cf.inverse().mul(&self.target_f);
                integrate_target(&mut t_c, &w, dt);
                self.target.x_ee_d = t_c;
                self.limit_lead(&x_ee.trans);
                self.target_f = x_cf.mul(&self.target.x_ee_d);
            }
            Mode::Task => {
                if let Some(i) = self.active {
                    let grasp = match GraspState::from_u8(s.hand.state) {
                        Some(GraspState::Holding) => task::Grasp::Holding,
                        Some(GraspState::ClosedEmpty) => task::Grasp::ClosedEmpty,
                        _ => task::Grasp::Open,
                    };
                    let db = self.cfg.manual.deadband;
                    let axes = axes.map(|a| if a.abs() < db { 0.0 } else { a.clamp(-1.0, 1.0) });
                    let out = self.runs[i].update(&TaskInput {
                        tick,
                        dt,
                        x_fc: &x_cf,
                        p_hand: x_cf.act_point(&x_ee.trans),
                        axes,
                        grasp,
                        presses: self.presses,
                        door: self.door_f.as_ref(),
                    });
                    self.target_f.trans = out.target;
                    if out.orient == task::OrientSpec::Chair {
                        // Keep last tick's orientation relative to the chair (continuous at
                        // the state's entry, turning with the chair after it).
                        self.target_f.rot = x_cf.rot * self.target.x_ee_d.rot;
                    }
                    if let Some((d, rate)) = out.hand_axis {
                        self.target_f.rot = turn_axis_toward(&self.target_f.rot, &d, rate * dt);
                    }
                    self.target.x_ee_d = x_cf.inverse().mul(&self.target_f);
                    self.limit_lead(&x_ee.trans);
                    self.target_f = x_cf.mul(&self.target.x_ee_d);
                    match out.hand {
                        HandSpec::Open => self.grasp_cmd = GraspCommand::Open as u8,
                        HandSpec::Close => self.grasp_cmd = GraspCommand::Close as u8,
                        HandSpec::Keep => {}
                    }
                    task_platform = out.platform;
                    task_bounds = out.boundaries;
                }
            }
            Mode::Hold | Mode::ManualBase | Mode::Following => {}
        }
        // 4. Arm: τ_m = τ_imp + τ_null + g_m (18)-(20).
        let mut tau = [0.0; ARM_DOF];
        if arm_ok {
            self.law.update(&self.model, q, dq, &self.target);
            tau.copy_from_slice(self.law.out.tau.as_slice());
        }
        // Momentum observer (for following mode and telemetry) on the commanded torques.
        let tau_ext_ok = arm_ok && tau.iter().all(|t| t.is_finite());
        if tau_ext_ok {
            self.obs.update(&self.model, q, dq, &tau, dt);
        }
        // 5. Platform: τ_b → admittance (9) → η_ref.
        let p_w = self.x_w.inverse().act_point(&x_ee.trans);
        let bounds = task::boundaries_with(&self.cfg.boundaries, task_bounds);
        let (bh1, bh2) = (h1(&bounds, p_w.x, p_w.y), h2(&bounds, p_w.y));
        let mut tau_b = [0.0; 2];
        let eta_ref = match self.mode {
            Mode::Hold => [0.0; 2],
            Mode::ManualArm | Mode::ManualBase => cmd.eta_d,
            Mode::WholeBody => {
                tau_b = platform_wrench(&self.cfg.boundaries, p_w.x, p_w.y); // (23)
                self.adm.update(tau_b, dt)
            }
            Mode::Following => {
                if tau_ext_ok {
                    tau_b = self.follow.platform_wrench(&self.model, q, &self.obs.r).0; // (24)
                }
                self.adm.update(tau_b, dt)
            }
            Mode::Task => match task_platform {
                PlatformCmd::Stop => {
                    self.adm.reset();
                    [0.0; 2]
                }
                PlatformCmd::Wbc => {
                    tau_b = platform_wrench(&bounds, p_w.x, p_w.y); // (23)
                    self.adm.update(tau_b, dt)
                }
                PlatformCmd::Forward(w) => {
                    // One degree of freedom from the whole-body controller, the heading from
                    // the task's absolute orientation controller.
                    tau_b = [platform_wrench(&bounds, p_w.x, p_w.y)[0], 0.0];
                    [self.adm.update(tau_b, dt)[0], w]
                }
                PlatformCmd::Drive(eta) => {
                    self.adm.reset();
                    eta
                }
            },
        };
        // 6. Safety filter: limits and the user-distance barrier.
        let held = s.hand.state == GraspState::Holding as u8;
        let p_hand = [x_ee.trans.x, x_ee.trans.y];
        let (eta_cmd, outcome) = self.safety.filter(eta_ref, self.state.eta_cmd, p_hand, [self.p_user.x, self.p_user.y], held, dt);
        if outcome == FilterOutcome::Failed {
            self.sup.qp_failed(tick);
        }
        // 7. Supervisor: measurements and the command about to go out.
        let had_fault = self.sup.fault.is_some();
        let ok = self.sup.check(tick, q, dq, &s.arm.tau_sensed, self.last_input_tick, &tau, &eta_cmd);
        if !ok && !had_fault && arm_ok {
            // Newly latched: hold the arm where it is, from this tick on.
            self.enter(Mode::Hold);
            self.law.update(&self.model, q, dq, &self.target);
            tau.copy_from_slice(self.law.out.tau.as_slice());
        }
        let stop = !ok || self.estop || self.mode == Mode::Hold;
        // 8. Velocity PI (8) → the chair's inverted input map → analog volts.
        let u = if stop {
            self.vel.reset();
            [0.0; 2]
        } else {
            let u = self.vel.update(eta_cmd, eta, dt);
            self.hw.chair_map.to_normalized(u, eta[0])
        };
        let u = if u.iter().all(|x| x.is_finite()) { u } else { [0.0; 2] };
        let (volts, _) = self.hw.analog_port.command_to_volts(u);
        // Final torque saturation; a non-finite torque never reaches the arm.
        let limits = self.cfg.supervisor.tau_max;
        if tau.iter().all(|t| t.is_finite()) {
            for k in 0..ARM_DOF {
                tau[k] = tau[k].clamp(-limits[k], limits[k]);
            }
            self.last_finite_tau = tau;
        } else {
            tau = self.last_finite_tau;
        }
        let stamp = s.stamp;
        self.command = CommandFrame {
            stamp,
            // Blind (no finite or no fresh arm state): brake rather than hold by impedance.
            arm: ArmCommand {
                stamp,
                tau,
                brake: (!arm_ok || self.sup.fault == Some(FaultReason::Stale(Source::Sensors))) as u8,
                reserved: [0; 7],
            },
            // Two channels stop the chair: the analog neutral and, on a fault or an
            // emergency stop, the power module's inhibit line (which still holds when the
            // analog output is stuck).
            analog: AnalogCommand { stamp, volts, inhibit: (self.sup.fault.is_some() || self.estop) as u8, reserved: [0; 7] },
            hand: HandCommand { stamp, grasp: self.grasp_cmd, reserved: [0; 7] },
        };
        // 9. State.
        let (fault, fault_source) = match self.sup.fault {
            None => (fault_code::NONE, 0),
            Some(FaultReason::NonFinite(src)) => (fault_code::NON_FINITE, src as u8),
            Some(FaultReason::OutOfRange(src)) => (fault_code::OUT_OF_RANGE, src as u8),
            Some(FaultReason::Stale(src)) => (fault_code::STALE, src as u8),
            Some(FaultReason::TorqueLimit) => (fault_code::TORQUE_LIMIT, 0),
            Some(FaultReason::QpFailed) => (fault_code::QP_FAILED, 0),
            Some(FaultReason::Overrun) => (fault_code::OVERRUN, 0),
            Some(FaultReason::Tracking) => (fault_code::TRACKING, 0),
        };
        let mut tau_ext = [0.0; ARM_DOF];
        tau_ext.copy_from_slice(self.obs.r.as_slice());
        self.state = RobotState {
            stamp,
            chair_pose: xi,
            eta,
            eta_ref,
            eta_cmd: if stop { [0.0; 2] } else { eta_cmd },
            tau_b,
            analog_u: u,
            ee_pose: pose6(&x_ee),
            ee_target: pose6(&self.target.x_ee_d),
            tau_cmd: tau,
            tau_ext,
            h: [bh1, bh2],
            user_distance: (x_ee.trans - self.p_user).xy().norm(),
            fault_tick: if self.sup.fault.is_some() { self.sup.fault_tick } else { 0 },
            head_switch_presses: self.presses,
            mode: self.mode as u8,
            manual_target: self.manual.target as u8,
            fault,
            fault_source,
            estop: self.estop as u8,
            safety: outcome as u8,
            grasp: s.hand.state,
            task: self.active.map_or(0, |i| i as u8 + 1),
            task_state: self.active.map_or(0, |i| self.runs[i].state as u8 + 1),
            task_outcome: match self.active.and_then(|i| self.runs[i].outcome) {
                None => 0,
                Some(Outcome::Success) => 1,
                Some(Outcome::Failure) => 2,
            },
            reserved: [0; 5],
            task_progress: self.active.map_or(0.0, |i| self.runs[i].progress),
            door: match &self.door_f {
                Some(d) => [d.door.trans.x, d.door.trans.y, d.door.rot[(1, 1)].atan2(d.door.rot[(0, 1)])],
                None => [0.0; 3],
            },
        };
        &self.command
    }
}
