//! The user commands that talk to a running daemon: requests (mode, task, switch, estop,
//! reset, shutdown) over iceoryx2 request-response with typed replies, `status` from the
//! published state, and `teleop` publishing 3D input.

use anyhow::{Result, anyhow};
use edan_hw::InputFrame;
use edan_runtime::access;
use edan_runtime::services::{self, topic};
use edan_runtime::*;
use iceoryx2::prelude::*;
use serde_json::json;
use std::process::ExitCode;
use std::time::{Duration, Instant};

/// Exit code: no daemon on the namespace.
pub const NO_DAEMON: u8 = 3;
/// Exit code: the daemon rejected the request.
pub const REJECTED: u8 = 4;

/// A connection to the daemon of a namespace.
pub struct Client {
    pub ns: String,
    pub node: Node<ipc::Service>,
    /// The daemon's key (None: this user cannot read it; requests go unsigned and are refused).
    pub key: Option<[u8; 32]>,
}

/// Connect, or say that no daemon runs on `ns`.
pub fn connect(ns: &str) -> Result<std::result::Result<Client, ExitCode>> {
    if !config::valid_namespace(ns) {
        return Err(anyhow!("--namespace {ns:?}: expected 1-32 characters of A-Z a-z 0-9 _ -"));
    }
    let alive = services::alive(ns, services::DAEMON_NODE).map_err(|e| {
        if e.to_string().contains("InsufficientPermissions") {
            anyhow!(
                "{e}: the daemon's shared memory in {} belongs to another user (iceoryx2 files are owner-only): commanding this robot needs the daemon's user (the runtime directory: {})",
                access::runtime_dir().display(),
                access::runtime_dir_origin()
            )
        } else {
            anyhow!("{e}")
        }
    })?;
    if alive.is_empty() {
        eprintln!(
            "error: no edan daemon is running on namespace '{ns}' in {} ({}; start one with `edan daemon --namespace {ns}`; another user's daemons are in that user's runtime directory)",
            access::runtime_dir().display(),
            access::runtime_dir_origin()
        );
        return Ok(Err(ExitCode::from(NO_DAEMON)));
    }
    let node = services::node(ns, &format!("edan-cli-{}", std::process::id())).map_err(|e| anyhow!("{e}"))?;
    let key = match access::read_key(ns) {
        Ok(k) => Some(k),
        Err(e) => {
            eprintln!("warning: {e}");
            None
        }
    };
    Ok(Ok(Client { ns: ns.to_string(), node, key }))
}

impl Client {
    /// Send one event; wait for the reply.
    pub fn request(&self, e: Event) -> Result<ControlReply> {
        self.request_with(ControlRequest::new(e))
    }

    /// Send one request; wait for the reply.
    pub fn request_with(&self, req: ControlRequest) -> Result<ControlReply> {
        let client = services::control_service(&self.node, &self.ns)
            .map_err(|e| anyhow!("{e}"))?
            .client_builder()
            .create()
            .map_err(|e| anyhow!("iceoryx2 client: {e:?}"))?;
        let pending = client.send_copy(req.signed(self.key.as_ref())).map_err(|e| anyhow!("sending the request: {e:?}"))?;
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(3) {
            if let Some(r) = pending.receive().map_err(|e| anyhow!("receiving the reply: {e:?}"))? {
                return Ok(*r.payload());
            }
            std::thread::sleep(Duration::from_micros(500));
        }
        Err(anyhow!("the daemon on namespace '{}' did not answer within 3 s", self.ns))
    }

    /// The latest state and loop statistics (waits up to 2 s for the first).
    pub fn status(&self) -> Result<(RobotState, LoopStats)> {
        let st = services::subscriber::<RobotState>(&self.node, &self.ns, topic::STATE).map_err(|e| anyhow!("{e}"))?;
        let lp = services::subscriber::<LoopStats>(&self.node, &self.ns, topic::LOOP).map_err(|e| anyhow!("{e}"))?;
        let (mut s, mut l) = (None, None);
        let t0 = Instant::now();
        while (s.is_none() || l.is_none()) && t0.elapsed() < Duration::from_secs(2) {
            while let Ok(Some(x)) = st.receive() {
                s = Some(*x.payload());
            }
            while let Ok(Some(x)) = lp.receive() {
                l = Some(*x.payload());
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        match s {
            Some(s) => Ok((s, l.unwrap_or_default())),
            None => Err(anyhow!("the daemon on namespace '{}' publishes no state", self.ns)),
        }
    }
}

/// Send `e` and report the reply; exit 0 accepted, 4 rejected.
pub fn send(ns: &str, e: Event, what: &str, as_json: bool) -> Result<ExitCode> {
    send_request(ns, ControlRequest::new(e), what, as_json)
}

/// Send a request (an event, or a task start by name) and report the reply.
pub fn send_request(ns: &str, req: ControlRequest, what: &str, as_json: bool) -> Result<ExitCode> {
    let c = match connect(ns)? {
        Ok(c) => c,
        Err(code) => return Ok(code),
    };
    let r = c.request_with(req)?;
    if as_json {
        println!("{}", json!({"request": what, "accepted": r.accepted == 1, "tick": r.tick, "reason": r.reason()}));
    } else if r.accepted == 1 {
        println!("{what}: accepted at tick {}", r.tick);
    } else {
        eprintln!("{what}: rejected: {}", r.reason());
    }
    Ok(if r.accepted == 1 { ExitCode::SUCCESS } else { ExitCode::from(REJECTED) })
}

pub fn fault_text(s: &RobotState) -> String {
    let src = ["arm state", "torque sensors", "encoders", "input", "command", "sensor stream"]
        .get(s.fault_source as usize)
        .copied()
        .unwrap_or("?");
    match s.fault {
        fault_code::NONE => "none".into(),
        fault_code::NON_FINITE => format!("non-finite value from {src} (tick {})", s.fault_tick),
        fault_code::OUT_OF_RANGE => format!("{src} out of range (tick {})", s.fault_tick),
        fault_code::STALE => format!("{src} stale (tick {})", s.fault_tick),
        fault_code::TORQUE_LIMIT => format!("torque command beyond a joint limit (tick {})", s.fault_tick),
        fault_code::QP_FAILED => format!("safety QP failed (tick {})", s.fault_tick),
        fault_code::OVERRUN => format!("sustained deadline overruns of the control loop (tick {})", s.fault_tick),
        fault_code::TRACKING => {
            format!("the chair does not follow its command (tick {}): analog output stuck or chair blocked", s.fault_tick)
        }
        c => format!("fault code {c} (tick {})", s.fault_tick),
    }
}

pub fn manual_target_name(t: u8) -> &'static str {
    ["translation", "rotation", "chair"].get(t as usize).copied().unwrap_or("?")
}

/// Task and state names for the codes in the state, from the packaged configuration's task
/// files (the daemon's own list when it runs the default configuration); codes otherwise.
pub fn task_names(s: &RobotState) -> Option<(String, String)> {
    static TASKS: std::sync::OnceLock<Vec<edan_control::TaskSpec>> = std::sync::OnceLock::new();
    if s.task == 0 {
        return None;
    }
    let tasks = TASKS.get_or_init(|| {
        edan_runtime::config::default_config_path()
            .and_then(edan_runtime::config::EdanConfig::load)
            .map(|c| c.task_specs)
            .unwrap_or_default()
    });
    let t = tasks.get(s.task as usize - 1);
    let task = t.map(|t| t.name.clone()).unwrap_or_else(|| format!("task {}", s.task));
    let state = t
        .and_then(|t| t.state.get((s.task_state as usize).wrapping_sub(1)))
        .map(|st| st.name.clone())
        .unwrap_or_else(|| format!("state {}", s.task_state));
    Some((task, state))
}

/// What the unexpected-contact stop in the state says, if one is in force.
pub fn contact_stop_text(s: &RobotState) -> Option<String> {
    match s.contact_stop {
        0 => None,
        CONTACT_STOP_CHAIR => Some("the chair was held by something (it slowed, falling behind its command): the chair stopped, the hand backed off; choose a mode or a task to go on".into()),
        k => Some(format!(
            "an unexpected contact (joint {}'s residual beyond what the mode or task state expects) stopped the robot: the chair stopped, the hand backed off; choose a mode or a task to go on",
            k - 1
        )),
    }
}

/// The task outcome code's name.
pub fn outcome_name(o: u8) -> &'static str {
    ["running", "succeeded", "failed"].get(o as usize).copied().unwrap_or("?")
}

pub fn status_json(s: &RobotState, l: &LoopStats) -> serde_json::Value {
    json!({
        "tick": s.stamp.tick,
        "time_s": s.stamp.time_ns as f64 * 1e-9,
        "mode": Mode::from_u8(s.mode).map(|m| m.name()).unwrap_or("?"),
        "manual_target": manual_target_name(s.manual_target),
        "task": match task_names(s) {
            None => serde_json::Value::Null,
            Some((task, state)) => json!({"name": task, "code": s.task, "state": state, "outcome": outcome_name(s.task_outcome), "progress": s.task_progress}),
        },
        "estop": s.estop == 1,
        "fault": if s.fault == 0 { serde_json::Value::Null } else { json!(fault_text(s)) },
        "contact_stop": contact_stop_text(s),
        "chair": {"pose": s.chair_pose, "eta": s.eta, "eta_cmd": s.eta_cmd},
        "ee": {"pose": s.ee_pose, "target": s.ee_target},
        "head_switch_presses": s.head_switch_presses,
        "tau_b": s.tau_b,
        "user_distance_m": s.user_distance,
        "grasp": s.grasp,
        "loop": {"ticks": l.ticks, "last_us": l.last_ns as f64 * 1e-3, "max_us": l.max_ns as f64 * 1e-3,
                 "deadline_misses": l.deadline_misses, "record_drops": l.record_drops, "refused": l.refused,
                 "realtime": l.realtime == 1, "sched_fifo": l.fifo == 1, "mlocked": l.locked == 1},
    })
}

pub fn status_text(s: &RobotState, l: &LoopStats) -> String {
    let mode = Mode::from_u8(s.mode).map(|m| m.name()).unwrap_or("?");
    let mut o = String::new();
    o += &format!(
        "tick {}  t = {:.3} s  mode {mode} ({})",
        s.stamp.tick,
        s.stamp.time_ns as f64 * 1e-9,
        manual_target_name(s.manual_target)
    );
    o += if s.estop == 1 { "  EMERGENCY STOP\n" } else { "\n" };
    o += &format!("fault: {}\n", fault_text(s));
    if let Some(c) = contact_stop_text(s) {
        o += &format!("contact stop: {c}\n");
    }
    if let Some((task, state)) = task_names(s) {
        o += &format!("task: {task}, state {state} ({}), progress {:.3}\n", outcome_name(s.task_outcome), s.task_progress);
    }
    o += &format!(
        "chair: x {:+.3} m  y {:+.3} m  θ {:+.1}°   v {:+.3} m/s  ω {:+.3} rad/s  (cmd {:+.3}, {:+.3})\n",
        s.chair_pose[0],
        s.chair_pose[1],
        s.chair_pose[2].to_degrees(),
        s.eta[0],
        s.eta[1],
        s.eta_cmd[0],
        s.eta_cmd[1]
    );
    o += &format!(
        "hand in C: [{:+.3}, {:+.3}, {:+.3}] m  target [{:+.3}, {:+.3}, {:+.3}]  user distance {:.3} m\n",
        s.ee_pose[0], s.ee_pose[1], s.ee_pose[2], s.ee_target[0], s.ee_target[1], s.ee_target[2], s.user_distance
    );
    o += &format!("platform wrench τ_b: [{:+.1} N, {:+.1} N·m]  h1 {:.3} m  h2 {:.3} m\n", s.tau_b[0], s.tau_b[1], s.h[0], s.h[1]);
    o += &format!("loop: {}\n", loop_text(l));
    o
}

/// The loop statistics in one line (`edan status` and its live view).
pub fn loop_text(l: &LoopStats) -> String {
    format!(
        "{} ticks, last {:.1} µs, max {:.1} µs, deadline misses {}, record drops {}, refused {}  [{}{}{}]",
        l.ticks,
        l.last_ns as f64 * 1e-3,
        l.max_ns as f64 * 1e-3,
        l.deadline_misses,
        l.record_drops,
        l.refused,
        if l.realtime == 1 { "wall clock" } else { "lockstep" },
        if l.fifo == 1 { ", SCHED_FIFO" } else { "" },
        if l.locked == 1 { ", mlocked" } else { "" }
    )
}

pub fn status(ns: &str, as_json: bool, watch: bool) -> Result<ExitCode> {
    let c = match connect(ns)? {
        Ok(c) => c,
        Err(code) => return Ok(code),
    };
    if watch {
        return crate::tui::watch(&c);
    }
    let (s, l) = c.status()?;
    if as_json {
        println!("{}", serde_json::to_string_pretty(&status_json(&s, &l))?);
    } else {
        print!("{}", status_text(&s, &l));
    }
    Ok(ExitCode::SUCCESS)
}

/// One parsed teleop line.
#[derive(Clone, Debug, PartialEq)]
pub enum TeleopLine {
    /// Set the axes.
    Axes([f64; 3]),
    /// Zero the axes.
    Zero,
    /// A head-switch press.
    Switch,
    /// A mode request.
    Mode(Mode),
    /// Emergency stop.
    Estop,
    /// Reset.
    Reset,
    /// Wait, s.
    Sleep(f64),
    /// Nothing (blank or comment).
    Nothing,
}

/// Parse a teleop line: `axes X Y Z` (each in [-1, 1]), `zero`, `switch`, `mode NAME`,
/// `estop`, `reset`, `sleep SECONDS`; `#` starts a comment.
pub fn parse_teleop_line(line: &str) -> std::result::Result<TeleopLine, String> {
    let line = line.split('#').next().unwrap_or("").trim();
    let mut w = line.split_whitespace();
    let Some(cmd) = w.next() else { return Ok(TeleopLine::Nothing) };
    let rest: Vec<&str> = w.collect();
    let nargs = |n: usize| if rest.len() == n { Ok(()) } else { Err(format!("`{cmd}` takes {n} argument(s), got {}", rest.len())) };
    match cmd {
        "axes" => {
            nargs(3)?;
            let mut a = [0.0; 3];
            for k in 0..3 {
                let v: f64 = rest[k].parse().map_err(|_| format!("axes value {} {:?} is not a number", k + 1, rest[k]))?;
                if !v.is_finite() || v.abs() > 1.0 {
                    return Err(format!("axes value {} = {v} is outside [-1, 1]", k + 1));
                }
                a[k] = v;
            }
            Ok(TeleopLine::Axes(a))
        }
        "zero" | "stop" => nargs(0).map(|_| TeleopLine::Zero),
        "switch" => nargs(0).map(|_| TeleopLine::Switch),
        "estop" => nargs(0).map(|_| TeleopLine::Estop),
        "reset" => nargs(0).map(|_| TeleopLine::Reset),
        "mode" => {
            nargs(1)?;
            Mode::from_name(rest[0]).map(TeleopLine::Mode).ok_or_else(|| format!("unknown mode {:?}", rest[0]))
        }
        "sleep" => {
            nargs(1)?;
            let s: f64 = rest[0].parse().map_err(|_| format!("sleep {:?} is not a number", rest[0]))?;
            if !(s.is_finite() && (0.0..=60.0).contains(&s)) {
                return Err(format!("sleep {s} is outside [0, 60] s"));
            }
            Ok(TeleopLine::Sleep(s))
        }
        _ => Err(format!("unknown command {cmd:?} (axes, zero, switch, mode, estop, reset, sleep)")),
    }
}

/// The teleop's publisher of 3D input.
pub struct TeleopOut {
    pub publisher: iceoryx2::port::publisher::Publisher<ipc::Service, TeleopFrame, ()>,
    key: Option<[u8; 32]>,
}

/// Why teleop cannot start: the daemon refuses this client's signature (the frames would all
/// be dropped, silently, by the daemon).
#[derive(Debug)]
pub struct TeleopRefused(pub String);

impl std::fmt::Display for TeleopRefused {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "teleop: the daemon refuses this client: {}", self.0)
    }
}

impl std::error::Error for TeleopRefused {}

impl TeleopOut {
    /// The publisher, after a signed ping the daemon must accept: a client without the
    /// daemon's key learns it here ([`TeleopRefused`]) instead of streaming frames the daemon
    /// drops.
    pub fn new(c: &Client) -> Result<TeleopOut> {
        let r = c.request(Event::new(EventKind::None, 0))?;
        if r.accepted != 1 {
            return Err(TeleopRefused(r.reason().to_string()).into());
        }
        Ok(TeleopOut {
            publisher: services::publisher::<TeleopFrame>(&c.node, &c.ns, topic::INPUT).map_err(|e| anyhow!("{e}"))?,
            key: c.key,
        })
    }
    pub fn send(&self, axes: [f64; 3]) {
        let f = InputFrame { axes, valid: 1, ..Default::default() };
        let _ = self.publisher.send_copy(TeleopFrame::signed(f, self.key.as_ref()));
    }
}

/// `edan teleop --stdin`: scripted lines; the current axes are published at 50 Hz while
/// the script runs; a bad line is reported with its number and skipped.
pub fn teleop_stdin(ns: &str) -> Result<ExitCode> {
    let c = match connect(ns)? {
        Ok(c) => c,
        Err(code) => return Ok(code),
    };
    let out = match TeleopOut::new(&c) {
        Ok(o) => o,
        Err(e) if e.is::<TeleopRefused>() => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(REJECTED));
        }
        Err(e) => return Err(e),
    };
    let mut axes = [0.0; 3];
    let mut bad = 0;
    let publish_for = |axes: [f64; 3], secs: f64| {
        let t0 = Instant::now();
        loop {
            out.send(axes);
            if t0.elapsed().as_secs_f64() >= secs {
                break;
            }
            std::thread::sleep(Duration::from_millis(20).min(Duration::from_secs_f64(secs)));
        }
    };
    // Lines as bytes: a line that is not UTF-8 is one bad line, not the end of the session.
    use std::io::BufRead;
    for (n, raw) in std::io::stdin().lock().split(b'\n').enumerate() {
        let mut raw = raw?;
        if raw.last() == Some(&b'\r') {
            raw.pop();
        }
        let parsed = match String::from_utf8(raw) {
            Ok(line) => parse_teleop_line(&line),
            Err(e) => Err(format!("not UTF-8 text (invalid byte at column {})", e.utf8_error().valid_up_to() + 1)),
        };
        match parsed {
            Err(e) => {
                bad += 1;
                eprintln!("stdin line {}: {e}; line skipped", n + 1);
            }
            Ok(TeleopLine::Nothing) => {}
            Ok(TeleopLine::Axes(a)) => {
                axes = a;
                out.send(axes);
            }
            Ok(TeleopLine::Zero) => {
                axes = [0.0; 3];
                out.send(axes);
            }
            Ok(TeleopLine::Sleep(s)) => publish_for(axes, s),
            Ok(other) => {
                let (e, what) = match other {
                    TeleopLine::Switch => (Event::new(EventKind::HeadSwitch, 0), "switch".to_string()),
                    TeleopLine::Mode(m) => (Event::new(EventKind::SetMode, m as u8), format!("mode {}", m.name())),
                    TeleopLine::Estop => (Event::new(EventKind::Estop, 0), "estop".into()),
                    _ => (Event::new(EventKind::Reset, 0), "reset".into()),
                };
                let r = c.request(e)?;
                if r.accepted == 1 {
                    println!("{what}: accepted at tick {}", r.tick);
                } else {
                    eprintln!("stdin line {}: {what}: rejected: {}", n + 1, r.reason());
                }
            }
        }
    }
    // End of script: stop publishing; the daemon's deadman zeroes the input after its timeout.
    Ok(if bad == 0 { ExitCode::SUCCESS } else { ExitCode::from(2) })
}

#[cfg(test)]
mod fuzz {
    use super::*;
    use proptest::prelude::*;

    /// The fuzz budget: `n` cases in the test suite, times `EDAN_FUZZ_SCALE` for a longer campaign
    /// (RELIABILITY.md).
    fn budget(n: u32) -> u32 {
        let scale: u32 = std::env::var("EDAN_FUZZ_SCALE").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
        n.saturating_mul(scale.max(1))
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: budget(20_000), failure_persistence: None, ..ProptestConfig::default() })]

        /// The fuzz target of the teleop line parser: any line gives a command or an error;
        /// accepted axes are always finite and within [-1, 1].
        #[test]
        fn any_teleop_line_parses_or_is_refused(line in "(axes|sleep|mode|zero|estop|#| |nan|inf|-|1e9|[0-9.eE+-]{1,12}|\\PC){0,8}") {
            match parse_teleop_line(&line) {
                Ok(TeleopLine::Axes(a)) => prop_assert!(a.iter().all(|x| x.is_finite() && x.abs() <= 1.0)),
                Ok(TeleopLine::Sleep(s)) => prop_assert!(s.is_finite() && s >= 0.0),
                _ => {}
            }
        }
    }

    #[test]
    fn hostile_axes_are_refused_with_the_reason() {
        for l in ["axes nan 0 0", "axes inf 0 0", "axes 1e308 0 0", "axes 0 0", "axes 0 0 0 0", "axes x 0 0", "sleep -1", "sleep nan"] {
            let e = parse_teleop_line(l).unwrap_err();
            assert!(!e.is_empty(), "{l}");
        }
    }
}
