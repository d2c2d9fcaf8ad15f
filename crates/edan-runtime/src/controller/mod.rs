//! The composed whole-body controller: one tick from a sensor frame, the user's input and
//! the events taken at the tick boundary to a command frame and the robot state. A plain
//! struct: no I/O, no clock (time is the tick), no allocation after construction, so the
//! daemon, the scenario runner and replay all run the same code.
//!
//! [`Controller::tick`] calls its stages in a fixed order (ARCHITECTURE.md, edan-runtime), one file each,
//! every stage's inputs and outputs a named struct:
//!
//! 1. [`estimate`]: encoders → odometry (Eq. (6)) and η; the arm's kinematics → [`Estimate`];
//! 2. [`events`]: head switch, the tick's events, the user's input → [`UserCommand`];
//! 3. [`targets`]: the mode's end-effector target (and a task's platform command and
//!    boundaries) → [`TargetOutput`];
//! 4. [`arm`]: the whole-body impedance torque, Eq. (18), Eq. (19), Eq. (20), and the momentum observer;
//! 5. [`platform`]: the platform reference through the admittance, Eq. (9), Eq. (23), Eq. (24) →
//!    [`PlatformReference`];
//! 6. [`actuation`]: the safety filter, the supervisor, the velocity PI of Eq. (8) through
//!    the chair's inverted input map to volts, torque saturation → the [`CommandFrame`];
//! 7. [`state`]: the published [`RobotState`].

mod actuation;
mod arm;
mod estimate;
mod events;
mod platform;
mod state;
mod targets;

pub use estimate::Estimate;
pub use events::UserCommand;
pub use platform::PlatformReference;
pub use targets::TargetOutput;

use crate::config::EdanConfig;
use crate::error::{Error, Result};
use crate::messages::*;
use edan_control::*;
use edan_hw::*;
use edan_model::platform::{Odometry, PlatformParams};
use edan_model::{Data, FrameIndex, Model, Se3, edan, forward_kinematics, update_frame_placement};
use nalgebra::Vector3;

/// What the controller must know about the hardware behind the frames, from its own
/// configuration (`[hardware]` of `assets/edan.toml`) — never from a simulator's scene.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HardwareInfo {
    /// Wheel encoders.
    pub encoders: EncoderConfig,
    /// Analog port voltages.
    pub analog_port: AnalogPortConfig,
    /// The chair's static input map (inverted for the velocity feed-forward).
    pub chair_map: ChairInputMap,
    /// Control period, s.
    pub dt: f64,
    /// The odometry's calibration (tyre radii and track over the URDF's).
    pub odometry: crate::config::OdometryCalibration,
}

impl HardwareInfo {
    /// The hardware `cfg` describes (its `[hardware]` table and `daemon.period_ns`).
    pub fn from_config(cfg: &EdanConfig) -> HardwareInfo {
        let h = &cfg.hardware;
        HardwareInfo { encoders: h.encoders, analog_port: h.analog_port, chair_map: h.chair_map, dt: cfg.dt(), odometry: h.odometry }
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
    /// The arm mount W in C (the boundaries of Eq. (21), Eq. (22), Eq. (23) are in W).
    x_mount_in_chair: Se3,
    /// The seated user's reference point in C (the safety filter's distance barrier).
    p_user_in_chair: Vector3<f64>,
    encoders: EncoderDecoder,
    wheel_velocity: WheelVelocity,
    odometry: Odometry,
    impedance: WholeBodyImpedance,
    observer: MomentumObserver,
    following: FollowingMap,
    admittance: Admittance,
    velocity_pi: VelocityController,
    safety: SafetyFilter,
    /// The user's and the chair's protection from the arm.
    protection: Protection,
    /// The check for unexpected contact with the world.
    contact: ContactMonitor,
    /// The contact stop in force: its tick and the joint that tripped it (cleared by entering
    /// a mode or a task).
    contact_stop: Option<(u64, usize)>,
    supervisor: Supervisor,
    manual: ManualMode,
    head_switch: Debouncer,
    mode: Mode,
    estop: bool,
    /// Whether a finite arm state has been seen (the first one sets the hold target).
    started: bool,
    /// The end-effector and elbow targets in C.
    target: ImpedanceTarget,
    /// The end-effector target in the floor frame F (whole-body and task modes).
    target_in_floor: Se3,
    last_input_tick: u64,
    grasp_cmd: u8,
    last_finite_tau: [f64; ARM_DOF],
    /// The gravity trim of the running task, N·m (`impedance.trim_rate`), and its bound.
    trim: [f64; ARM_DOF],
    trim_max: [f64; ARM_DOF],
    /// Kinematics of the posture's reference (the elbow target that goes with it).
    posture_data: Data,
    /// The elbow's target where no posture is set: where it was when the mode began.
    elbow_home: Vector3<f64>,
    /// Last tick's wheel angles and counts (the supervisor's encoder checks).
    wheels_prev: Option<([f64; 2], [u32; 2])>,
    head_switch_presses: u32,
    /// One run per configured task, built once (starting a task allocates nothing).
    tasks: Vec<TaskRun>,
    active_task: Option<usize>,
    pending_door: Option<DoorDetection>,
    door_in_floor: Option<DoorFrames>,
    /// The command of the last tick.
    pub command: CommandFrame,
    /// The state after the last tick.
    pub state: RobotState,
}

fn pose6(x: &Se3) -> [f64; 6] {
    let r = edan_control::impedance::rotation_vector(&x.rot);
    [x.trans.x, x.trans.y, x.trans.z, r.x, r.y, r.z]
}

impl Controller {
    /// A controller for the arm `model` (root at C, see `edan::arm_options`), the laws'
    /// configuration and the hardware behind the frames. `head_debounce_ticks` filters the
    /// raw head switch.
    pub fn new(model: Model, cfg: ControlConfig, hw: HardwareInfo, head_debounce_ticks: u32) -> Result<Controller> {
        cfg.validate().map_err(|e| Error::Control(e.into()))?;
        let robot = |what: String| Error::Robot { file: "the arm model".into(), what };
        let frame = |name: &str| model.frame_id(name).map_err(|e| robot(format!("the URDF has no frame `{name}`: {e}")));
        let (ee, elbow, w, user) =
            (frame(edan::FRAME_EE)?, frame(edan::FRAME_ELBOW)?, frame(edan::FRAME_ARM_BASE)?, frame(edan::FRAME_USER)?);
        if model.nv() != ARM_DOF {
            return Err(robot(format!("the arm model has {} joints, the frames carry {ARM_DOF}", model.nv())));
        }
        let mut data = Data::new(&model);
        forward_kinematics(&model, &mut data, &[0.0; ARM_DOF]);
        let x_mount_in_chair = update_frame_placement(&model, &mut data, w);
        let x_seat_in_chair = update_frame_placement(&model, &mut data, user);
        let p_user_in_chair = x_seat_in_chair.trans;
        let protection =
            Protection::new(&model, cfg.protection, &x_seat_in_chair, edan::FRAME_USER, ee).map_err(|e| robot(e.to_string()))?;
        let mut params = PlatformParams::from_model(&model).map_err(|e| robot(e.to_string()))?;
        // The calibrated track; the calibrated radii scale the wheel angles (estimate.rs).
        params.track *= hw.odometry.track_scale;
        let impedance = WholeBodyImpedance::new(&model, cfg.impedance, ee, elbow);
        let mut observer = MomentumObserver::new(&model, cfg.following.observer_gain);
        observer.fast_gain = cfg.contact.observer_gain;
        let (lower, upper) = (model.lower_limits(), model.upper_limits());
        let mut limits = [[f64::NEG_INFINITY, f64::INFINITY]; ARM_DOF];
        for (k, l) in limits.iter_mut().enumerate() {
            *l = [lower[k], upper[k]];
        }
        let contact = ContactMonitor::new(cfg.contact, limits);
        let mut following = FollowingMap::new(&model, ee, cfg.following.pinv_damping);
        following.deadband = cfg.following.deadband;
        let safety = SafetyFilter::new(cfg.safety).map_err(|e| Error::Control(e.into()))?;
        Ok(Controller {
            cfg,
            hw,
            data,
            ee,
            elbow,
            x_mount_in_chair,
            p_user_in_chair,
            encoders: EncoderDecoder::new(hw.encoders),
            wheel_velocity: WheelVelocity::new(params, VELOCITY_WINDOW),
            odometry: Odometry::new(params, [0.0; 3], [0.0; 2]),
            impedance,
            observer,
            following,
            admittance: Admittance::new(cfg.admittance),
            velocity_pi: VelocityController::new(cfg.velocity),
            safety,
            protection,
            contact,
            contact_stop: None,
            supervisor: Supervisor::new(cfg.supervisor),
            manual: ManualMode::new(cfg.manual),
            head_switch: Debouncer::new(head_debounce_ticks.max(1)),
            mode: Mode::Hold,
            estop: false,
            started: false,
            target: ImpedanceTarget { x_ee_d: Se3::identity(), p_elbow_d: Vector3::zeros() },
            target_in_floor: Se3::identity(),
            last_input_tick: 0,
            grasp_cmd: GraspCommand::Open as u8,
            last_finite_tau: [0.0; ARM_DOF],
            trim: [0.0; ARM_DOF],
            posture_data: Data::new(&model),
            elbow_home: Vector3::zeros(),
            trim_max: std::array::from_fn(|k| cfg.impedance.trim_share * model.joints[k + 1].effort_limit.min(1e6)),
            wheels_prev: None,
            head_switch_presses: 0,
            tasks: Vec::new(),
            active_task: None,
            pending_door: None,
            door_in_floor: None,
            command: CommandFrame::default(),
            state: RobotState::default(),
            model,
        })
    }

    /// Whether turning the last arm joint turns the tool frame about its own z and nothing
    /// else (the tool on the last axis, its z along it), checked by forward kinematics at a
    /// posture away from the zero and the same posture with the last joint turned.
    fn last_axis_is_the_tools_z(&self) -> bool {
        let mut data = Data::new(&self.model);
        let mut q: [f64; ARM_DOF] = std::array::from_fn(|k| 0.3 + 0.1 * k as f64 * if k % 2 == 0 { 1.0 } else { -1.0 });
        forward_kinematics(&self.model, &mut data, &q);
        let a = update_frame_placement(&self.model, &mut data, self.ee);
        q[ARM_DOF - 1] += 0.5;
        forward_kinematics(&self.model, &mut data, &q);
        let b = update_frame_placement(&self.model, &mut data, self.ee);
        let rel = a.rot.transpose() * b.rot;
        let expect = *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), 0.5).matrix();
        (rel - expect).norm() < 1e-9 && (a.trans - b.trans).norm() < 1e-9
    }

    /// The controller a configuration describes, on the robot of `urdf` (the URDF's text;
    /// `urdf_name` names it in errors): its laws, its hardware, its head-switch debounce
    /// and its tasks. The one way the daemon, scenarios and replay build it.
    pub fn from_config(cfg: &EdanConfig, urdf: &str, urdf_name: &str) -> Result<Controller> {
        let model =
            Model::from_urdf_str_with(urdf, &edan::arm_options()).map_err(|source| Error::Model { file: urdf_name.into(), source })?;
        let ctl = Controller::new(model, cfg.control, HardwareInfo::from_config(cfg), cfg.daemon.head_switch_debounce_ticks).map_err(
            |e| match e {
                Error::Robot { what, .. } => Error::Robot { file: urdf_name.into(), what },
                e => e,
            },
        )?;
        // A task state's posture is one angle per arm joint, inside the joint's limits; its
        // wrist roll an angle of the last joint, inside that joint's limits.
        let (lo, hi) = (ctl.model.lower_limits(), ctl.model.upper_limits());
        // `wrist_roll` turns the hand about the tool's z by turning the last joint: it needs
        // this arm's tool frame on the last joint's axis, its z along it.
        if cfg.task_specs.iter().any(|t| t.state.iter().any(|s| s.wrist_roll.is_some())) && !ctl.last_axis_is_the_tools_z() {
            return Err(Error::Robot {
                file: urdf_name.into(),
                what: "a task state sets wrist_roll, but the tool frame's z is not the last arm joint's axis".into(),
            });
        }
        for t in &cfg.task_specs {
            for s in &t.state {
                if let Some(q) = s.wrist_roll {
                    let k = ARM_DOF - 1;
                    if !(lo[k] <= q && q <= hi[k]) {
                        return Err(Error::Robot {
                            file: urdf_name.into(),
                            what: format!(
                                "task {:?}, state {:?}: wrist_roll = {q} rad is outside the last joint's limits [{}, {}]",
                                t.name, s.name, lo[k], hi[k]
                            ),
                        });
                    }
                }
                let Some(p) = &s.posture else { continue };
                let at = format!("task {:?}, state {:?}: posture = {p:?}", t.name, s.name);
                if p.len() != lo.len() {
                    return Err(Error::Robot {
                        file: urdf_name.into(),
                        what: format!("{at}: expected {} angles, one per arm joint", lo.len()),
                    });
                }
                if let Some(k) = (0..p.len()).find(|&k| !(lo[k] <= p[k] && p[k] <= hi[k])) {
                    return Err(Error::Robot {
                        file: urdf_name.into(),
                        what: format!("{at}: joint {k} at {} rad is outside its limits [{}, {}]", p[k], lo[k], hi[k]),
                    });
                }
            }
        }
        Ok(ctl.with_tasks(&cfg.task_specs))
    }

    /// The shared-control tasks this controller can run (`TaskStart` with code i + 1 starts
    /// `tasks[i]`).
    pub fn with_tasks(mut self, tasks: &[TaskSpec]) -> Controller {
        self.tasks = tasks.iter().map(|t| TaskRun::new(t.clone(), Vector3::zeros())).collect();
        self
    }

    /// Names of the configured tasks, in code order.
    pub fn task_names(&self) -> impl Iterator<Item = &str> {
        self.tasks.iter().map(|r| r.spec.name.as_str())
    }

    /// The running task, if any.
    pub fn task(&self) -> Option<&TaskRun> {
        self.active_task.map(|i| &self.tasks[i])
    }

    /// Whether the running task waits for a door detection, its first or a `look` state's
    /// fresh one (perception then runs on the next depth image and hands the result over
    /// with [`Self::set_door`]); a task that has ended waits for nothing, so failed
    /// detections are retried only until the task's detection state gives up.
    pub fn wants_door(&self) -> bool {
        // Only while the task runs: one that has ended (no door found) retries nothing.
        let running = self.active_task.is_some_and(|i| self.tasks[i].outcome.is_none());
        // A first detection, or a fresh one a `look` state asks for.
        let wanted = self.door_in_floor.is_none() || self.active_task.is_some_and(|i| self.tasks[i].wants_look());
        self.mode == Mode::Task && running && wanted && self.pending_door.is_none()
    }

    /// A door detection in C, taken at the coming tick: the tick expresses it in F with the
    /// odometry pose and the task's door model.
    pub fn set_door(&mut self, det: &DoorDetection) {
        self.pending_door = Some(*det);
    }

    /// What the running task knows of its door (None without a running task).
    pub fn door_model(&self) -> Option<&edan_control::perception::DoorModel> {
        self.active_task.map(|i| &self.tasks[i].spec.door)
    }

    /// The arm model.
    pub fn model(&self) -> &Model {
        &self.model
    }

    /// The platform parameters (from the URDF: wheel radius, track, casters).
    pub fn platform_params(&self) -> PlatformParams {
        self.odometry.params
    }

    /// How many times the safety QP was solved by clarabel so far (the allocating path).
    pub fn safety_solves(&self) -> u64 {
        self.safety.solves
    }

    /// The protection's last distances and barrier (the user's body and the chair).
    pub fn protection(&self) -> &Protection {
        &self.protection
    }

    /// The unexpected-contact check's last result.
    pub fn contact(&self) -> &ContactMonitor {
        &self.contact
    }

    /// The current mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// One control tick. Returns the command to write.
    pub fn tick(&mut self, s: &SensorFrame, input: &InputFrame, events: &EventFrame) -> &CommandFrame {
        let est = self.estimate(s);
        let user = self.take_inputs(s, input, events, est.arm_ok);
        let targets = self.arm_target(s, &est, &user);
        let mut tau = self.arm_torque(s, &est);
        self.check_contact(s, &est, &user, &mut tau);
        let platform = self.platform_reference(s, &est, &user, &targets, tau.observed);
        let act = self.actuate(s, &est, &platform, &mut tau.tau);
        self.publish_state(s, &est, &user, &platform, &act, &tau.tau);
        &self.command
    }
}
