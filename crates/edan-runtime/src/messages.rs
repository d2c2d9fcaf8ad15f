//! The daemon's own payloads (beyond edan-hw's sensor and command frames): the events taken
//! at a tick boundary, the robot state published every tick, loop statistics, and the CLI's
//! request/reply pair. All `#[repr(C)]`, fixed size, zero-copy over iceoryx2.

use edan_hw::Stamp;
use iceoryx2::prelude::ZeroCopySend;

/// Operating modes (`edan mode <...>`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum Mode {
    /// Arm held in gravity-compensated impedance at its pose, chair stopped.
    #[default]
    Hold = 0,
    /// 3D input moves the end effector (translation; the head switch steps to rotation, then the chair).
    ManualArm = 1,
    /// 3D input drives the chair (forward, turn).
    ManualBase = 2,
    /// Whole-body control: the 3D input moves the hand in the floor frame; past the
    /// boundaries of Eq. (21), Eq. (22) the chair follows (Eq. (23)).
    WholeBody = 3,
    /// Following: a push on the hand moves the chair (Eq. (24)).
    Following = 4,
    /// A shared-control task runs (`edan task <name>`; entered only through a task start).
    Task = 5,
}

impl Mode {
    /// All modes with their CLI names.
    pub const ALL: [(Mode, &'static str); 6] = [
        (Mode::Hold, "hold"),
        (Mode::ManualArm, "manual-arm"),
        (Mode::ManualBase, "manual-base"),
        (Mode::WholeBody, "whole-body"),
        (Mode::Following, "following"),
        (Mode::Task, "task"),
    ];
    /// From a wire byte.
    pub fn from_u8(b: u8) -> Option<Mode> {
        Self::ALL.iter().find(|(m, _)| *m as u8 == b).map(|(m, _)| *m)
    }
    /// From the CLI name.
    pub fn from_name(s: &str) -> Option<Mode> {
        Self::ALL.iter().find(|(_, n)| *n == s).map(|(m, _)| *m)
    }
    /// The CLI name.
    pub fn name(self) -> &'static str {
        Self::ALL.iter().find(|(m, _)| *m == self).map(|(_, n)| *n).unwrap_or("?")
    }
}

/// What a user or another process asks of the controller, taken at a tick boundary.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[repr(u8)]
pub enum EventKind {
    /// No event (an empty slot).
    #[default]
    None = 0,
    /// Switch mode; `arg` is the [`Mode`] code.
    SetMode = 1,
    /// A head-switch press (from the CLI; the physical switch arrives in the sensor frame).
    HeadSwitch = 2,
    /// Emergency stop (latched).
    Estop = 3,
    /// Clear an emergency stop or a latched fault (recovery only on this explicit command).
    Reset = 4,
    /// Start a shared-control task; `arg` is the task code.
    TaskStart = 5,
    /// Cancel the running task.
    TaskCancel = 6,
    /// Stop the daemon: the robot is brought to its safe state first.
    Shutdown = 7,
    /// Close (`arg` = 1) or open (`arg` = 0) the hand.
    Grasp = 8,
    /// The daemon's report of sustained deadline overruns: latches the safe state.
    Overrun = 9,
}

impl EventKind {
    /// From a wire byte.
    pub fn from_u8(b: u8) -> Option<EventKind> {
        use EventKind::*;
        [None, SetMode, HeadSwitch, Estop, Reset, TaskStart, TaskCancel, Shutdown, Grasp, Overrun].into_iter().find(|k| *k as u8 == b)
    }
}

/// One event.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("edan::Event")]
#[repr(C)]
pub struct Event {
    /// [`EventKind`] code.
    pub kind: u8,
    /// Argument (mode or task code).
    pub arg: u8,
    /// Padding (zero).
    pub reserved: [u8; 6],
}

impl Event {
    /// An event of `kind` with `arg`.
    pub fn new(kind: EventKind, arg: u8) -> Event {
        Event { kind: kind as u8, arg, reserved: [0; 6] }
    }
}

/// Most events one tick takes (more wait for the next tick).
pub const MAX_EVENTS: usize = 8;

/// The events taken at one tick boundary, in the order they were accepted.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::EventFrame")]
#[repr(C)]
pub struct EventFrame {
    /// Stamp of the tick that takes them.
    pub stamp: Stamp,
    /// Number of valid entries.
    pub count: u32,
    /// Padding (zero).
    pub reserved: u32,
    /// Events.
    pub events: [Event; MAX_EVENTS],
}

impl EventFrame {
    /// Append; false when full.
    pub fn push(&mut self, e: Event) -> bool {
        if (self.count as usize) < MAX_EVENTS {
            self.events[self.count as usize] = e;
            self.count += 1;
            true
        } else {
            false
        }
    }
    /// The valid events.
    pub fn as_slice(&self) -> &[Event] {
        &self.events[..(self.count as usize).min(MAX_EVENTS)]
    }
}

/// [`RobotState::contact_stop`] when the chair's check (not an arm joint's residual) stopped
/// the robot: one past the arm joints' codes `1..=ARM_DOF`.
pub const CONTACT_STOP_CHAIR: u8 = edan_hw::ARM_DOF as u8 + 1;

/// Fault codes in [`RobotState::fault`].
pub mod fault_code {
    /// No fault.
    pub const NONE: u8 = 0;
    /// Non-finite value (see `fault_source`).
    pub const NON_FINITE: u8 = 1;
    /// Reading out of range.
    pub const OUT_OF_RANGE: u8 = 2;
    /// Stale data.
    pub const STALE: u8 = 3;
    /// Torque command beyond a joint's limit.
    pub const TORQUE_LIMIT: u8 = 4;
    /// Safety QP failed.
    pub const QP_FAILED: u8 = 5;
    /// The analog port's output left its valid band.
    pub const ANALOG_FAULT: u8 = 6;
    /// Sustained deadline overruns (wall-clock mode).
    pub const OVERRUN: u8 = 7;
    /// The chair did not follow its command (see `FaultReason::Tracking`).
    pub const TRACKING: u8 = 8;
}

/// The controller's state after a tick, published every tick (`edan status` reads it).
/// Everything in it is a function of the recorded inputs, so it replays bit for bit.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::RobotState")]
#[repr(C)]
pub struct RobotState {
    /// Stamp.
    pub stamp: Stamp,
    /// Odometry pose of C in the floor frame: x, y (m), θ (rad).
    pub chair_pose: [f64; 3],
    /// Estimated chair velocity η (m/s, rad/s).
    pub eta: [f64; 2],
    /// Reference velocity before the safety filter.
    pub eta_ref: [f64; 2],
    /// Commanded velocity after the safety filter.
    pub eta_cmd: [f64; 2],
    /// Platform force/torque τ_b driving the admittance (N, N·m).
    pub tau_b: [f64; 2],
    /// Normalized analog-port command (forward, turn) in [−1, 1].
    pub analog_u: [f64; 2],
    /// End-effector pose in C: position (m), rotation vector (rad).
    pub ee_pose: [f64; 6],
    /// End-effector target in C: position (m), rotation vector (rad).
    pub ee_target: [f64; 6],
    /// Commanded joint torques, N·m.
    pub tau_cmd: [f64; 8],
    /// Momentum-observer estimate of external joint torques, N·m.
    pub tau_ext: [f64; 8],
    /// Spring elongations h1, h2 of Eq. (21), Eq. (22), m.
    pub h: [f64; 2],
    /// Distance between the hand and the user, m.
    pub user_distance: f64,
    /// Tick at which the fault latched.
    pub fault_tick: u64,
    /// Head-switch presses counted.
    pub head_switch_presses: u32,
    /// [`Mode`] code.
    pub mode: u8,
    /// Manual target: 0 translation, 1 rotation, 2 chair.
    pub manual_target: u8,
    /// [`fault_code`].
    pub fault: u8,
    /// Source of a NON_FINITE / OUT_OF_RANGE / STALE fault (edan-control's `Source` order).
    pub fault_source: u8,
    /// 1 while the emergency stop is latched.
    pub estop: u8,
    /// Safety filter outcome: 0 unchanged, 1 modified, 2 failed.
    pub safety: u8,
    /// Hand state code.
    pub grasp: u8,
    /// Running task: its code (1-based index of the configured tasks; 0: none).
    pub task: u8,
    /// The task's state (1-based index in its file; 0: none).
    pub task_state: u8,
    /// The task's outcome: 0 running, 1 success, 2 failure.
    pub task_outcome: u8,
    /// The unexpected-contact stop: 0 none, `k + 1` when joint `k`'s residual tripped it,
    /// [`CONTACT_STOP_CHAIR`] when the chair was held by something (the chair stopped and the hand backed off; it
    /// holds until a mode or task is entered).
    pub contact_stop: u8,
    /// Padding (zero).
    pub reserved: [u8; 4],
    /// Progress along the task state's fixture (arc: rad; line: m).
    pub task_progress: f64,
    /// The door estimate in F: hinge x, y (m), push heading (rad); all zero without one.
    pub door: [f64; 3],
}

/// A door detection handed to the controller (perception's result in the chair frame C at
/// the tick it was taken), recorded so that replay gives the controller the same estimate.
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::DoorMsg")]
#[repr(C)]
pub struct DoorMsg {
    /// Stamp of the tick that takes it.
    pub stamp: Stamp,
    /// Door plane normal toward the camera (C).
    pub normal: [f64; 3],
    /// A point of the plane (C), m.
    pub plane_point: [f64; 3],
    /// Handle blob centre (C), m.
    pub handle_centroid: [f64; 3],
    /// Handle blob ends along the door (C), m.
    pub handle_ends: [f64; 6],
    /// Plane RMS residual, m.
    pub plane_rms: f64,
    /// Normal's standard error, rad.
    pub normal_sigma: f64,
    /// Handle centroid's standard error, m.
    pub handle_sigma: f64,
    /// Plane inliers.
    pub plane_inliers: u32,
    /// Handle pixels.
    pub handle_pixels: u32,
}

impl DoorMsg {
    /// From a detection.
    pub fn from_detection(stamp: Stamp, d: &edan_control::DoorDetection) -> DoorMsg {
        let v = |x: &nalgebra::Vector3<f64>| [x.x, x.y, x.z];
        let [a, b] = d.handle_ends;
        DoorMsg {
            stamp,
            normal: v(&d.normal),
            plane_point: v(&d.plane_point),
            handle_centroid: v(&d.handle_centroid),
            handle_ends: [a.x, a.y, a.z, b.x, b.y, b.z],
            plane_rms: d.plane_rms,
            normal_sigma: d.normal_sigma,
            handle_sigma: d.handle_sigma,
            plane_inliers: d.plane_inliers as u32,
            handle_pixels: d.handle_pixels as u32,
        }
    }

    /// Back to a detection.
    pub fn detection(&self) -> edan_control::DoorDetection {
        let v = |x: &[f64]| nalgebra::Vector3::new(x[0], x[1], x[2]);
        edan_control::DoorDetection {
            normal: v(&self.normal),
            plane_point: v(&self.plane_point),
            plane_rms: self.plane_rms,
            plane_inliers: self.plane_inliers as usize,
            normal_sigma: self.normal_sigma,
            handle_centroid: v(&self.handle_centroid),
            handle_ends: [v(&self.handle_ends[..3]), v(&self.handle_ends[3..])],
            handle_pixels: self.handle_pixels as usize,
            handle_sigma: self.handle_sigma,
        }
    }
}

/// Loop statistics: the one channel that measures the machine rather than the robot (it
/// differs between two runs of the same scenario; every other channel is identical).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::LoopStats")]
#[repr(C)]
pub struct LoopStats {
    /// Stamp.
    pub stamp: Stamp,
    /// Ticks run.
    pub ticks: u64,
    /// Duration of the last tick's work (read to write), ns.
    pub last_ns: u64,
    /// Longest tick so far, ns.
    pub max_ns: u64,
    /// Deadline misses (wall-clock mode).
    pub deadline_misses: u64,
    /// Records the recorder could not take (counted, never silent).
    pub record_drops: u64,
    /// Lateness of the last wake-up against its deadline, ns (wall-clock mode).
    pub wake_late_ns: u64,
    /// Requests and teleop frames refused for a missing or wrong signature (see `access`).
    pub refused: u64,
    /// 1 in wall-clock mode, 0 in lockstep.
    pub realtime: u8,
    /// 1 when SCHED_FIFO was granted.
    pub fifo: u8,
    /// 1 when mlockall succeeded.
    pub locked: u8,
    /// Padding (zero).
    pub reserved: [u8; 5],
}

/// A CLI request: one [`Event`], or a status query (kind `None`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::ControlRequest")]
#[repr(C)]
pub struct ControlRequest {
    /// The event asked for.
    pub event: Event,
    /// For a task start: the task's name (UTF-8, zero-padded), which the daemon resolves to
    /// the code of its configured task (the client need not know the daemon's task list).
    pub name: [u8; 32],
    /// The sender's clock, ns (see `access`).
    pub nonce: u64,
    /// BLAKE3 keyed MAC over the nonce and [`Self::signed_bytes`].
    pub mac: [u8; 32],
}

impl ControlRequest {
    /// A request for `event` (unsigned: see [`Self::signed`]).
    pub fn new(event: Event) -> ControlRequest {
        ControlRequest { event, name: [0; 32], nonce: 0, mac: [0; 32] }
    }

    /// The bytes the MAC covers: the event and the name.
    pub fn signed_bytes(&self) -> [u8; 40] {
        let mut b = [0u8; 40];
        b[0] = self.event.kind;
        b[1] = self.event.arg;
        b[2..8].copy_from_slice(&self.event.reserved);
        b[8..].copy_from_slice(&self.name);
        b
    }

    /// This request signed with `key` (unsigned without one).
    pub fn signed(mut self, key: Option<&[u8; 32]>) -> ControlRequest {
        (self.nonce, self.mac) = crate::access::sign(key, &self.signed_bytes());
        self
    }

    /// A request to start the task called `name` (at most 32 bytes).
    pub fn start_task(name: &str) -> Option<ControlRequest> {
        let b = name.as_bytes();
        if b.is_empty() || b.len() > 32 {
            return None;
        }
        let mut r = ControlRequest::new(Event::new(EventKind::TaskStart, 0));
        r.name[..b.len()].copy_from_slice(b);
        Some(r)
    }

    /// The task name carried, if any.
    pub fn task_name(&self) -> Option<&str> {
        let n = self.name.iter().position(|c| *c == 0).unwrap_or(32);
        if n == 0 { None } else { std::str::from_utf8(&self.name[..n]).ok() }
    }
}

/// A teleop client's 3D input, signed (see `access`).
#[derive(Clone, Copy, Debug, Default, PartialEq, ZeroCopySend)]
#[type_name("edan::TeleopFrame")]
#[repr(C)]
pub struct TeleopFrame {
    /// The input.
    pub frame: edan_hw::InputFrame,
    /// The sender's clock, ns.
    pub nonce: u64,
    /// BLAKE3 keyed MAC over the nonce and [`Self::signed_bytes`].
    pub mac: [u8; 32],
}

impl TeleopFrame {
    /// The bytes the MAC covers: the axes, source and valid flag.
    pub fn signed_bytes(&self) -> [u8; 26] {
        let mut b = [0u8; 26];
        for k in 0..3 {
            b[8 * k..8 * k + 8].copy_from_slice(&self.frame.axes[k].to_le_bytes());
        }
        b[24] = self.frame.source;
        b[25] = self.frame.valid;
        b
    }

    /// `frame`, signed with `key` (unsigned without one).
    pub fn signed(frame: edan_hw::InputFrame, key: Option<&[u8; 32]>) -> TeleopFrame {
        let mut t = TeleopFrame { frame, nonce: 0, mac: [0; 32] };
        (t.nonce, t.mac) = crate::access::sign(key, &t.signed_bytes());
        t
    }
}

/// Longest reason text in a reply.
pub const REASON_LEN: usize = 120;

/// The reply to a [`ControlRequest`].
#[derive(Clone, Copy, Debug, PartialEq, ZeroCopySend)]
#[type_name("edan::ControlReply")]
#[repr(C)]
pub struct ControlReply {
    /// 1 accepted, 0 rejected.
    pub accepted: u8,
    /// Padding (zero).
    pub reserved: [u8; 3],
    /// Length of `reason`.
    pub reason_len: u32,
    /// The tick that takes the event (when accepted).
    pub tick: u64,
    /// Why it was rejected (UTF-8).
    pub reason: [u8; REASON_LEN],
}

impl ControlReply {
    /// Accepted at `tick`.
    pub fn accepted(tick: u64) -> Self {
        ControlReply { accepted: 1, reserved: [0; 3], reason_len: 0, tick, reason: [0; REASON_LEN] }
    }
    /// Rejected, with a reason (cut at a character boundary to fit).
    pub fn rejected(tick: u64, why: &str) -> Self {
        let mut r = ControlReply { accepted: 0, reserved: [0; 3], reason_len: 0, tick, reason: [0; REASON_LEN] };
        let mut n = why.len().min(REASON_LEN);
        while !why.is_char_boundary(n) {
            n -= 1;
        }
        r.reason[..n].copy_from_slice(&why.as_bytes()[..n]);
        r.reason_len = n as u32;
        r
    }
    /// The reason text.
    pub fn reason(&self) -> &str {
        std::str::from_utf8(&self.reason[..(self.reason_len as usize).min(REASON_LEN)]).unwrap_or("(invalid reason text)")
    }
}
