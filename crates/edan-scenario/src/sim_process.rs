//! The simulator as its own process (`edan sim serve`), on the same services as the real
//! robot's drivers would use: it publishes `sensor` (and `ground_truth`, `device_input`)
//! for tick k and waits for the daemon's `command` of tick k before stepping. Lockstep
//! handshakes are iceoryx2 events (`tick_sensor`, `tick_command`): neither side polls
//! faster than it must, and nothing depends on either side's speed, so a run with the
//! simulator in its own process records exactly what the in-process run records.

use crate::scenario::{LoadedScenario, ScriptedUser};
use crate::sim_backend::SimBackend;
use edan_hw::{CommandFrame, GroundTruth, InputFrame, SensorFrame};
use edan_runtime::backend::{Backend, BackendError, CameraInfo};
use edan_runtime::services::{self, topic};
use edan_sim::scene::Scene;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Topic of the simulated 3D input device (the scripted user's hand on it).
pub const DEVICE_INPUT: &str = "device_input";
const TICK_SENSOR: &str = "tick_sensor";
const TICK_COMMAND: &str = "tick_command";
/// How long the simulator process waits for a command before its watchdog applies the safe one.
const WATCHDOG: Duration = Duration::from_millis(200);
/// Node name prefix of the side that drives the simulator (daemon or scenario runner).
pub const CLIENT_PREFIX: &str = "edan-sim-client-";

fn event_ports(
    node: &Node<ipc::Service>,
    ns: &str,
    notify: &str,
    listen: &str,
) -> edan_runtime::Result<(Notifier<ipc::Service>, Listener<ipc::Service>)> {
    let f = |t: &str| {
        node.service_builder(&services::service_name(ns, t)?)
            .event()
            .max_notifiers(4)
            .max_listeners(4)
            .max_nodes(32)
            .open_or_create()
            .map_err(|e| services::err(&format!("event {t}"), e))
    };
    let n = f(notify)?.notifier_builder().create().map_err(|e| services::err("notifier", e))?;
    let l = f(listen)?.listener_builder().create().map_err(|e| services::err("listener", e))?;
    Ok((n, l))
}

/// Why a wait for the other side's sample of a tick ended without it.
#[derive(Debug)]
enum Wait {
    /// The other side is ahead (it was restarted, or this side was).
    Ahead { tick: u64, at: u64 },
    /// Nothing within the timeout.
    Timeout { tick: u64, secs: f64 },
    /// `give_up` said so.
    Stopped,
}

impl std::fmt::Display for Wait {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Wait::Ahead { tick, at } => write!(f, "expected tick {tick}, the other side is at tick {at}: restart it"),
            Wait::Timeout { tick, secs } => write!(f, "nothing for tick {tick} within {secs:.1} s"),
            Wait::Stopped => write!(f, "stopped"),
        }
    }
}

/// Wait for a sample of `sub` with `tick`, waking on `listener`; `timeout` without one is an
/// error; samples of older ticks are skipped.
fn wait_tick<T: Copy + std::fmt::Debug + ZeroCopySend + 'static>(
    sub: &Subscriber<ipc::Service, T, ()>,
    listener: &Listener<ipc::Service>,
    tick: u64,
    stamp: impl Fn(&T) -> u64,
    timeout: Duration,
    give_up: &dyn Fn() -> bool,
    idle: &dyn Fn(),
) -> Result<T, Wait> {
    let t0 = Instant::now();
    let mut spins = 0u32;
    loop {
        while let Ok(Some(s)) = sub.receive() {
            let v = *s.payload();
            let k = stamp(&v);
            if k == tick {
                return Ok(v);
            }
            if k > tick {
                return Err(Wait::Ahead { tick, at: k });
            }
        }
        if t0.elapsed() > timeout {
            return Err(Wait::Timeout { tick, secs: timeout.as_secs_f64() });
        }
        if give_up() {
            return Err(Wait::Stopped);
        }
        // The other side usually answers within microseconds: poll briefly, then sleep on
        // the event until it notifies.
        if spins < 2000 {
            spins += 1;
            std::hint::spin_loop();
            if spins % 64 == 0 {
                std::thread::yield_now();
            }
            continue;
        }
        idle();
        let _ = listener.timed_wait(|_| {}, Duration::from_millis(50));
    }
}

/// The daemon's side: a [`Backend`] whose simulator runs in another process.
pub struct SimProcessBackend {
    ns: String,
    _node: Node<ipc::Service>,
    sensor: Subscriber<ipc::Service, SensorFrame, ()>,
    input: Subscriber<ipc::Service, InputFrame, ()>,
    truth_sub: Subscriber<ipc::Service, GroundTruth, ()>,
    command: Publisher<ipc::Service, CommandFrame, ()>,
    notifier: Notifier<ipc::Service>,
    listener: Listener<ipc::Service>,
    tick: u64,
    truth: Option<GroundTruth>,
    /// How long to wait for the simulator's frame of a tick before giving up.
    pub timeout: Duration,
    /// How long to wait for its first frame (the simulator process starting).
    pub startup_timeout: Duration,
    child: Option<std::process::Child>,
    /// Why the simulator process is taken for dead (its reads fail at once from then on).
    dead: Option<String>,
    camera: Option<CameraInfo>,
}

impl SimProcessBackend {
    /// Connect to the simulator process of namespace `ns` (started by `child`, if the
    /// daemon started it).
    pub fn connect(ns: &str, child: Option<std::process::Child>) -> crate::Result<SimProcessBackend> {
        let node = services::node(ns, &format!("{CLIENT_PREFIX}{}", std::process::id()))?;
        let (notifier, listener) = event_ports(&node, ns, TICK_COMMAND, TICK_SENSOR)?;
        Ok(SimProcessBackend {
            ns: ns.into(),
            sensor: services::subscriber::<SensorFrame>(&node, ns, topic::SENSOR)?,
            input: services::subscriber::<InputFrame>(&node, ns, DEVICE_INPUT)?,
            truth_sub: services::subscriber::<GroundTruth>(&node, ns, topic::TRUTH)?,
            command: services::publisher::<CommandFrame>(&node, ns, topic::COMMAND)?,
            notifier,
            listener,
            _node: node,
            tick: 0,
            truth: None,
            timeout: Duration::from_secs(5),
            startup_timeout: Duration::from_secs(60),
            child,
            dead: None,
            camera: None,
        })
    }

    /// Start `edan sim serve` as a child process and connect to it.
    pub fn spawn(
        exe: &std::path::Path,
        ns: &str,
        scene: &std::path::Path,
        seed: u64,
        scenario: Option<&std::path::Path>,
    ) -> crate::Result<SimProcessBackend> {
        let mut cmd = std::process::Command::new(exe);
        cmd.args(["sim", "serve", "--namespace", ns, "--seed", &seed.to_string(), "--scene"]).arg(scene);
        if let Some(s) = scenario {
            cmd.arg("--scenario").arg(s);
        }
        cmd.stdin(std::process::Stdio::null());
        let child = cmd.spawn().map_err(|source| edan_runtime::Error::Io { path: exe.display().to_string(), source })?;
        let mut b = Self::connect(ns, Some(child))?;
        // The process's camera is its scene's (it publishes its images itself).
        b.camera = Scene::load(scene).ok().filter(|s| s.camera.enabled).map(|s| CameraInfo { rate_hz: s.camera.rate_hz });
        Ok(b)
    }
}

impl Drop for SimProcessBackend {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            // The simulator stops by itself once the daemon's node is gone; do not wait forever.
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(3) {
                if let Ok(Some(_)) = c.try_wait() {
                    return;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Backend for SimProcessBackend {
    fn read(&mut self, s: &mut SensorFrame, input: &mut InputFrame) -> Result<(), BackendError> {
        if let Some(why) = &self.dead {
            return Err(BackendError::Gone { peer: self.peer(), what: why.clone() });
        }
        let Err(e) = self.read_tick(s, input) else { return Ok(()) };
        // Gone for good (its node is dead), or only late?
        let alive = services::alive(&self.ns, services::SIM_NODE).map(|v| !v.is_empty()).unwrap_or(false);
        if !alive {
            self.dead = Some(e.to_string());
            return Err(BackendError::Gone { peer: self.peer(), what: e.to_string() });
        }
        Err(BackendError::Link { peer: self.peer(), what: e.to_string() })
    }

    fn write(&mut self, cmd: &CommandFrame) -> Result<(), BackendError> {
        self.command.send_copy(*cmd).map_err(|e| BackendError::Link { peer: self.peer(), what: format!("send command: {e:?}") })?;
        let _ = self.notifier.notify();
        Ok(())
    }

    fn step(&mut self) {
        self.tick += 1;
    }

    fn camera(&self) -> Option<CameraInfo> {
        self.camera
    }

    fn publishes_frames(&self) -> bool {
        true
    }
}

impl SimProcessBackend {
    fn peer(&self) -> String {
        format!("simulator process on namespace '{}'", self.ns)
    }

    /// The ground truth the simulator process published with this tick's frames.
    pub fn ground_truth(&self) -> Option<GroundTruth> {
        self.truth
    }

    fn read_tick(&mut self, s: &mut SensorFrame, input: &mut InputFrame) -> Result<(), Wait> {
        let never = || false;
        let nothing = || {};
        // The first frame waits for the simulator to start (building its world takes a
        // while on a loaded machine); later frames are due within `timeout`.
        let t = if self.tick == 0 { self.startup_timeout } else { self.timeout };
        *s = wait_tick(&self.sensor, &self.listener, self.tick, |f| f.stamp.tick, t, &never, &nothing)?;
        *input = wait_tick(&self.input, &self.listener, self.tick, |f| f.stamp.tick, t, &never, &nothing)?;
        self.truth = Some(wait_tick(&self.truth_sub, &self.listener, self.tick, |f| f.stamp.tick, t, &never, &nothing)?);
        Ok(())
    }
}

/// `edan sim serve`: run the simulated world of `scene` (and the scripted user of
/// `scenario`, if given) for the daemon of namespace `ns`, until the daemon goes away or
/// `stop` is set.
pub fn serve(ns: &str, scene: Scene, seed: u64, scenario: Option<&LoadedScenario>, stop: &AtomicBool) -> crate::Result<u64> {
    services::cleanup_dead(ns)?;
    if let Some(pid) = services::alive(ns, services::SIM_NODE)?.first() {
        return Err(crate::Error::Runtime(edan_runtime::Error::Ipc {
            what: format!("namespace '{ns}'"),
            cause: format!("a simulator process already serves it (pid {pid})"),
        }));
    }
    let node = services::node(ns, services::SIM_NODE)?;
    let sensor = services::publisher::<SensorFrame>(&node, ns, topic::SENSOR)?;
    let input = services::publisher::<InputFrame>(&node, ns, DEVICE_INPUT)?;
    let truth = services::publisher::<GroundTruth>(&node, ns, topic::TRUTH)?;
    let command = services::subscriber::<CommandFrame>(&node, ns, topic::COMMAND)?;
    let (notifier, listener) = event_ports(&node, ns, TICK_SENSOR, TICK_COMMAND)?;
    let dt = scene.sim.dt;
    let scene_neutral = scene.analog_port.reference_volts;
    let mut be = match scenario {
        Some(sc) => sc.sim_backend(seed)?,
        None => SimBackend::new(scene, seed)?,
    };
    let mut user = ScriptedUser::default();
    let mut step_i = 0;
    let (mut s, mut i) = (SensorFrame::default(), InputFrame::default());
    let mut k = 0u64;
    let mut last_cmd = CommandFrame::default();
    let neutral = scene_neutral;
    let mut last_daemon_check = Instant::now();
    // SAFETY: getppid has no preconditions.
    let parent = unsafe { libc::getppid() };
    let mut daemon_seen = false;
    loop {
        if let Some(sc) = scenario {
            user.act(&sc.scenario, k, dt, &mut step_i, Some(&mut be));
        }
        be.read(&mut s, &mut i)?;
        let g = be.ground_truth().unwrap_or_default();
        let e = |x| services::err("publish", x);
        sensor.send_copy(s).map_err(e)?;
        input.send_copy(i).map_err(e)?;
        truth.send_copy(g).map_err(e)?;
        let _ = notifier.notify();
        // Wait for the command of tick k; give up when the daemon is gone.
        let give_up = || {
            if stop.load(Ordering::Relaxed) {
                return true;
            }
            // Started by a daemon that has died (even by SIGKILL, which leaves its iceoryx2
            // node to be found dead later): the parent changed.
            // SAFETY: getppid has no preconditions.
            if unsafe { libc::getppid() } != parent {
                return true;
            }
            if last_daemon_check.elapsed() > Duration::from_millis(300) {
                last_daemon_check = Instant::now();
                let alive = !services::alive_prefix(ns, CLIENT_PREFIX).unwrap_or_default().is_empty();
                daemon_seen |= alive;
                return !alive && daemon_seen;
            }
            false
        };
        let give_up = std::cell::RefCell::new(give_up);
        // While waiting, repeat this tick's frames now and then: a subscriber that connected
        // after the first send gets them (duplicates of a tick are skipped by the reader).
        let last_sent = std::cell::Cell::new(Instant::now());
        let resend = || {
            if last_sent.get().elapsed() > Duration::from_millis(100) {
                last_sent.set(Instant::now());
                let _ = sensor.send_copy(s);
                let _ = input.send_copy(i);
                let _ = truth.send_copy(g);
                let _ = notifier.notify();
            }
        };
        // The backend's watchdog: no command for WATCHDOG, the devices get the safe command
        // (analog neutral, inhibit, arm braked), as a real driver's would. In lockstep the
        // world does not advance meanwhile, and the next command overwrites all of it, so a
        // daemon that is only slow changes nothing.
        let waiting = Instant::now();
        let tripped = std::cell::Cell::new(false);
        let be_cell = std::cell::RefCell::new(&mut be);
        let safe_state = |why: &str| {
            if !tripped.get() {
                tripped.set(true);
                let mut safe = last_cmd;
                safe.stamp = s.stamp;
                safe.analog.volts = [neutral; 2];
                safe.analog.inhibit = 1;
                safe.arm.tau = [0.0; 8];
                safe.arm.brake = 1;
                let _ = be_cell.borrow_mut().write(&safe);
                eprintln!("edan sim serve: watchdog: {why} (tick {k}): chair inhibited, arm braked");
            }
        };
        let idle = || {
            resend();
            if waiting.elapsed() > WATCHDOG {
                safe_state(&format!("no command within {} ms", WATCHDOG.as_millis()));
            }
        };
        match wait_tick(&command, &listener, k, |c| c.stamp.tick, Duration::from_secs(3600), &|| (give_up.borrow_mut())(), &idle) {
            Ok(c) => {
                be_cell.borrow_mut().write(&c)?;
                last_cmd = c;
            }
            Err(_) => {
                safe_state("the daemon is gone");
                return Ok(k);
            }
        }
        be.step();
        k += 1;
    }
}
