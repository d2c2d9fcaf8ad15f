//! The daemon: the tick executor on one control thread at the configured period, its
//! iceoryx2 services (sensor, command, input, state, loop statistics, ground truth; the CLI's
//! request-response), the recorder thread, and the two clocks:
//!
//! - lockstep (default with the simulator): tick k's command from tick k's sensor frame and
//!   the inputs taken at tick k's boundary; paced at `pace` × real time (0: as fast as
//!   possible), so nothing the controller computes depends on the machine's speed;
//! - wall clock (`realtime`): absolute deadlines with `clock_nanosleep`, SCHED_FIFO and
//!   `mlockall` when permitted (a warning when not), every deadline miss counted.
//!
//! The control thread does no file I/O and no logging; requests and inputs are polled at
//! the tick boundary without blocking.

use crate::backend::{Backend, SimBackend};
use crate::config::EdanConfig;
use crate::controller::{Controller, HardwareInfo};
use crate::executor::Executor;
use crate::messages::*;
use crate::record::{RecordSummary, Recorder, RunInfo};
use crate::services::{self, topic};
use edan_hw::{CommandFrame, InputFrame, SensorFrame};
use edan_sim::scene::Scene;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

/// Which backend the daemon drives.
#[derive(Clone, Debug, PartialEq)]
pub enum BackendKind {
    /// The simulator inside the daemon.
    Sim,
    /// The simulator as its own process on the same services (`edan sim serve`).
    SimProcess,
}

/// How the daemon runs.
pub struct DaemonOptions {
    /// Configuration.
    pub config: EdanConfig,
    /// Scene (default: the configuration's).
    pub scene: Option<PathBuf>,
    /// Backend.
    pub backend: BackendKind,
    /// Record to this file.
    pub record: Option<PathBuf>,
    /// Wall-clock mode.
    pub realtime: bool,
    /// Lockstep pace (1 = real time, 0 = as fast as possible).
    pub pace: f64,
    /// Stop after this many ticks.
    pub max_ticks: Option<u64>,
    /// Seed of the simulated world.
    pub seed: Option<u64>,
    /// The `edan` executable, to start `edan sim serve` for the sim-process backend.
    pub sim_exe: Option<PathBuf>,
    /// Faults injected into the in-process simulator (`--faults FILE`).
    pub faults: Option<edan_sim::faults::Faults>,
}

/// A histogram of durations at 1 µs resolution up to 20 ms (allocated once, before the
/// loop), for the deadline statistics of wall-clock mode.
#[derive(Debug)]
pub struct Histogram {
    bins: Vec<u32>,
    n: u64,
    max_ns: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram { bins: vec![0; 20_001], n: 0, max_ns: 0 }
    }
}

impl Histogram {
    /// Count one duration.
    pub fn add(&mut self, ns: u64) {
        let b = ((ns / 1000) as usize).min(self.bins.len() - 1);
        self.bins[b] += 1;
        self.n += 1;
        self.max_ns = self.max_ns.max(ns);
    }
    /// The `q` quantile (0..1), µs (upper edge of its bin).
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.n == 0 {
            return f64::NAN;
        }
        let target = (q * self.n as f64).ceil().max(1.0) as u64;
        let mut acc = 0u64;
        for (i, c) in self.bins.iter().enumerate() {
            acc += *c as u64;
            if acc >= target {
                return (i + 1) as f64;
            }
        }
        self.max_ns as f64 * 1e-3
    }
    /// Samples.
    pub fn count(&self) -> u64 {
        self.n
    }
    /// Largest, µs.
    pub fn max_us(&self) -> f64 {
        self.max_ns as f64 * 1e-3
    }
    /// "p50 a µs, p99 b µs, p99.9 c µs, max d µs".
    pub fn summary(&self) -> String {
        format!(
            "p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs",
            self.quantile_us(0.5),
            self.quantile_us(0.99),
            self.quantile_us(0.999),
            self.max_us()
        )
    }
}

/// How the daemon ended.
#[derive(Debug)]
pub struct DaemonExit {
    /// Ticks run.
    pub ticks: u64,
    /// Why it stopped.
    pub reason: String,
    /// The recording.
    pub record: Option<RecordSummary>,
    /// Final loop statistics.
    pub stats: LoopStats,
    /// Warnings (permissions for SCHED_FIFO or mlockall).
    pub warnings: Vec<String>,
    /// Backend reads and writes that failed (the robot held safe meanwhile), and the last error.
    pub backend_errors: (u64, String),
    /// Depth images published.
    pub depth_images: u64,
    /// Tick work durations (read to write).
    pub work: Histogram,
    /// Wake-up lateness against the deadline (paced modes).
    pub wake: Histogram,
}

fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes the timespec we pass.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn sleep_until(deadline_ns: u64) {
    let ts =
        libc::timespec { tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t, tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long };
    // SAFETY: an absolute sleep on the monotonic clock; EINTR simply returns early.
    unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
}

/// Try SCHED_FIFO at `priority` and mlockall; returns (fifo granted, locked, warnings).
pub fn realtime_setup(priority: i32, lock: bool) -> (bool, bool, Vec<String>) {
    let mut w = Vec::new();
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: plain syscalls on this thread / process with valid arguments.
    let fifo = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0;
    if !fifo {
        w.push(format!(
            "SCHED_FIFO priority {priority} not permitted ({}): running with normal scheduling; grant CAP_SYS_NICE or an rtprio limit for real-time priority",
            std::io::Error::last_os_error()
        ));
    }
    let locked = lock && unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0;
    if lock && !locked {
        w.push(format!("mlockall failed ({}): memory may be paged; raise the memlock limit", std::io::Error::last_os_error()));
    }
    (fifo, locked, w)
}

/// The daemon's key file, removed when the daemon ends.
struct KeyFile(std::path::PathBuf);

impl Drop for KeyFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// Run the daemon until a shutdown request, `stop`, or `max_ticks`.
pub fn run(opts: DaemonOptions, stop: &AtomicBool) -> Result<DaemonExit, String> {
    let cfg = &opts.config;
    let ns = cfg.daemon.namespace.clone();
    services::cleanup_dead(&ns)?;
    if let Some(pid) = services::alive(&ns, services::DAEMON_NODE)?.first() {
        return Err(format!(
            "a daemon is already running on namespace '{ns}' (pid {pid}): stop it with `edan shutdown --namespace {ns}` or choose another namespace"
        ));
    }
    let node = services::node(&ns, services::DAEMON_NODE)?;
    let server = services::control_service(&node, &ns)?
        .server_builder()
        .create()
        .map_err(|e| format!("namespace '{ns}' is taken by another daemon (its control service has a server): {e:?}"))?;
    let state_pub = services::publisher::<RobotState>(&node, &ns, topic::STATE)?;
    let loop_pub = services::publisher::<LoopStats>(&node, &ns, topic::LOOP)?;
    let input_sub = services::subscriber::<TeleopFrame>(&node, &ns, topic::INPUT)?;
    // Only holders of this daemon's key may command it (see `access`).
    let (key_path, key) = crate::access::create_key(&ns, cfg.daemon.access_group.as_deref())?;
    let mut verifier = crate::access::Verifier::new(key);
    let _key_file = KeyFile(key_path);
    // In-process, the daemon publishes the backend's sensor frames; a separate simulator
    // process publishes them itself.
    let sensor_pub = match opts.backend {
        BackendKind::Sim => Some(services::publisher::<SensorFrame>(&node, &ns, topic::SENSOR)?),
        BackendKind::SimProcess => None,
    };
    let command_pub = match opts.backend {
        BackendKind::Sim => Some(services::publisher::<CommandFrame>(&node, &ns, topic::COMMAND)?),
        BackendKind::SimProcess => None, // the backend publishes the commands
    };

    let scene_path = opts.scene.clone().unwrap_or_else(|| cfg.scene_path());
    let scene_text = std::fs::read_to_string(&scene_path).map_err(|e| format!("{}: {e}", scene_path.display()))?;
    let scene = Scene::load(&scene_path).map_err(|e| e.to_string())?;
    if (scene.sim.dt * 1e9).round() as u64 != cfg.daemon.period_ns {
        return Err(format!(
            "{}: sim.dt = {} s differs from daemon.period_ns = {} ns",
            scene_path.display(),
            scene.sim.dt,
            cfg.daemon.period_ns
        ));
    }
    let seed = opts.seed.unwrap_or(scene.sim.seed);
    let ctl = Controller::new(
        crate::scenario::arm_model(&scene)?,
        cfg.control,
        HardwareInfo::from_scene(&scene),
        cfg.daemon.head_switch_debounce_ticks,
    )?
    .with_tasks(&cfg.task_specs);
    let backend: Box<dyn Backend> = match opts.backend {
        BackendKind::Sim => {
            let mut be = SimBackend::new(scene.clone(), seed)?;
            if let Some(f) = &opts.faults {
                be.robot.faults = f.clone();
            }
            Box::new(be)
        }
        BackendKind::SimProcess => {
            if services::alive(&ns, services::SIM_NODE)?.is_empty() {
                let exe = opts.sim_exe.clone().ok_or("no `edan` executable given to start the simulator process")?;
                Box::new(crate::sim_process::SimProcessBackend::spawn(&exe, &ns, &scene_path, seed, None)?)
            } else {
                Box::new(crate::sim_process::SimProcessBackend::connect(&ns, None)?)
            }
        }
    };
    let info = RunInfo {
        clock: if opts.realtime { "realtime" } else { "lockstep" }.into(),
        config_toml: cfg.text.clone(),
        scene_toml: scene_text,
        scene_path: scene_path.display().to_string(),
        scenario_toml: String::new(),
        seed,
        backend: match opts.backend {
            BackendKind::Sim => "sim",
            BackendKind::SimProcess => "sim-process",
        }
        .into(),
        tasks_toml: cfg.task_texts.clone(),
    };
    let recorder = match &opts.record {
        Some(p) => Some(Recorder::start(p, &info, cfg.daemon.record_queue, !opts.realtime, cfg.daemon.viz_rate_hz)?),
        None => None,
    };
    let depth_pub = if scene.camera.enabled && opts.backend == BackendKind::Sim {
        Some(services::depth_service(&node, &ns)?.publisher_builder().create().map_err(|e| services::err("publisher depth", e))?)
    } else {
        None
    };
    let mut depth_images = 0u64;
    let depth_record_every = ((scene.camera.rate_hz / cfg.daemon.depth_record_hz).round() as u64).max(1);
    let mut ex = Executor::new(ctl, backend, recorder);
    // With a depth publisher the daemon offers every image to perception itself.
    ex.reads_camera = depth_pub.is_none();
    let mut warnings = Vec::new();
    if opts.realtime {
        let (fifo, locked, w) = realtime_setup(cfg.daemon.realtime.priority, cfg.daemon.realtime.lock_memory);
        ex.stats.realtime = 1;
        ex.stats.fifo = fifo as u8;
        ex.stats.locked = locked as u8;
        // Said at start-up, before the loop runs (the control thread itself never logs).
        for x in &w {
            eprintln!("warning: {x}");
        }
        warnings = w;
    }

    // Wall clock: door perception (milliseconds, allocating) runs on its own thread; the
    // loop copies the image into one of two preallocated buffers and takes the result at a
    // later tick boundary (recorded on /door, so replay is still exact). Lockstep runs it
    // between ticks, deterministically.
    let perception = if opts.realtime && depth_pub.is_some() { Some(PerceptionWorker::start(ex.perception)) } else { None };
    let mut perception_in_flight = false;
    let period = cfg.daemon.period_ns;
    let deadman_ticks = cfg.daemon.deadman_ms * 1_000_000 / period;
    let mut teleop = InputFrame::default();
    let mut last_teleop_tick: Option<u64> = None;
    let mut shutdown = false;
    let mut reason = String::from("max ticks reached");
    let mut consecutive_misses = 0u64;
    let mut overrun_reported = false;
    let mut work_hist = Histogram::default();
    let mut wake_hist = Histogram::default();
    let start = now_ns();
    let mut k: u64 = 0;
    loop {
        if stop.load(Ordering::Relaxed) {
            reason = "signal".into();
            shutdown = true;
        }
        if opts.max_ticks.is_some_and(|m| k >= m) && !shutdown {
            break;
        }
        // Pace: the deadline of tick k.
        if opts.realtime || opts.pace > 0.0 {
            let scale = if opts.realtime { 1.0 } else { 1.0 / opts.pace };
            let deadline = start + (k as f64 * period as f64 * scale) as u64;
            let now = now_ns();
            if now < deadline {
                sleep_until(deadline);
            }
            let woke = now_ns();
            ex.stats.wake_late_ns = woke.saturating_sub(deadline);
            wake_hist.add(ex.stats.wake_late_ns);
        }
        let tick = ex.backend_tick();
        if let Some(w) = &perception {
            if let Some(r) = w.poll() {
                perception_in_flight = false;
                if ex.ctl.wants_door() {
                    ex.hand_over_door(r);
                }
            }
        }
        // Inputs and requests taken at this tick boundary.
        let mut events = EventFrame::default();
        let mut estop_queued = false;
        while let Ok(Some(req)) = server.receive() {
            let p = req.payload();
            if let Err(why) = verifier.check(p.nonce, &p.mac, &p.signed_bytes()) {
                ex.stats.refused = verifier.refused;
                let _ = req.send_copy(ControlReply::rejected(tick, why.text()));
                continue;
            }
            let mut e = req.payload().event;
            let kind = EventKind::from_u8(e.kind);
            // A task start by name: the code of the configured task of that name.
            let mut unknown_task = false;
            if kind == Some(EventKind::TaskStart) {
                if let Some(name) = req.payload().task_name() {
                    match ex.ctl.task_names().position(|n| n == name) {
                        Some(i) => e.arg = i as u8 + 1,
                        None => unknown_task = true,
                    }
                }
            }
            let reply = if shutdown {
                ControlReply::rejected(tick, "the daemon is shutting down")
            } else if kind == Some(EventKind::None) {
                ControlReply::accepted(tick) // a ping
            } else if unknown_task {
                ControlReply::rejected(tick, "no task of that name is configured (daemon.tasks in the configuration)")
            } else if estop_queued && !matches!(kind, Some(EventKind::Estop) | Some(EventKind::Shutdown)) {
                ControlReply::rejected(tick, "the emergency stop is latched: `edan reset` releases it")
            } else {
                match ex.ctl.validate(&e) {
                    Err(why) => ControlReply::rejected(tick, why),
                    Ok(()) if kind == Some(EventKind::Shutdown) => {
                        shutdown = true;
                        reason = "shutdown requested".into();
                        ControlReply::accepted(tick)
                    }
                    Ok(()) => {
                        if events.push(e) {
                            estop_queued |= kind == Some(EventKind::Estop);
                            ControlReply::accepted(tick)
                        } else {
                            ControlReply::rejected(tick, "too many requests in one tick: try again")
                        }
                    }
                }
            };
            let _ = req.send_copy(reply);
        }
        while let Ok(Some(s)) = input_sub.receive() {
            let t = s.payload();
            if verifier.check(t.nonce, &t.mac, &t.signed_bytes()).is_ok() {
                teleop = t.frame;
                last_teleop_tick = Some(tick);
            }
            ex.stats.refused = verifier.refused;
        }
        // Deadman: no teleop input for deadman_ms means zero velocity.
        let fresh = last_teleop_tick.is_some_and(|t| tick - t <= deadman_ticks);
        let input = InputFrame {
            axes: if fresh && teleop.valid != 0 { teleop.axes } else { [0.0; 3] },
            source: teleop.source,
            valid: 1,
            ..Default::default()
        };
        if opts.realtime && !overrun_reported && consecutive_misses >= cfg.daemon.realtime.overrun_limit {
            // Sustained overruns: the safe state, recorded as an event so replay sees it.
            overrun_reported = events.push(Event::new(EventKind::Overrun, 0));
        }
        if shutdown {
            // The last tick brings the robot to its safe state: chair neutral, arm held.
            events.push(Event::new(EventKind::SetMode, Mode::Hold as u8));
        }
        let work_ns = ex.tick(&mut events, Some(&input))?;
        work_hist.add(work_ns);
        if opts.realtime {
            // A miss: this tick's work ended after the next tick's deadline.
            if ex.stats.wake_late_ns + work_ns > period {
                ex.stats.deadline_misses += 1;
                consecutive_misses += 1;
            } else {
                consecutive_misses = 0;
            }
        }
        let _ = state_pub.send_copy(ex.ctl.state);
        if let Some(p) = &sensor_pub {
            let _ = p.send_copy(ex.sensor);
        }
        if let Some(p) = &command_pub {
            let _ = p.send_copy(ex.command);
        }
        if k % 10 == 0 {
            let _ = loop_pub.send_copy(ex.stats);
        }
        // The camera's image, rendered straight into shared memory (zero-copy) when due.
        // On the wall clock the simulated camera renders only when perception needs an image:
        // a 320×240 ray-cast image takes 18-38 ms here, which 30 Hz on the loop thread cannot
        // afford (the real camera is its own device).
        let want_image = !opts.realtime || (ex.ctl.wants_door() && !perception_in_flight);
        if let Some(p) = depth_pub.as_ref().filter(|_| want_image) {
            if ex.backend.depth_due() {
                if let Ok(mut sample) = p.loan_uninit() {
                    // SAFETY: DepthImage is plain numbers, for which all-zero bytes are valid.
                    let mut sample = unsafe {
                        std::ptr::write_bytes(sample.payload_mut().as_mut_ptr(), 0, 1);
                        sample.assume_init()
                    };
                    if ex.backend.read_depth(sample.payload_mut()).unwrap_or(false) {
                        match &perception {
                            None => ex.offer_depth(sample.payload()),
                            Some(w) if ex.ctl.wants_door() && !perception_in_flight => {
                                perception_in_flight = w.submit(sample.payload());
                            }
                            Some(_) => {}
                        }
                        if depth_images % depth_record_every == 0 {
                            if let Some(r) = ex.recorder.as_mut() {
                                r.push_depth(sample.payload());
                            }
                        }
                        if sample.send().is_ok() {
                            depth_images += 1;
                        }
                    }
                }
            }
        }
        k += 1;
        if shutdown {
            break;
        }
    }
    let _ = loop_pub.send_copy(ex.stats);
    let record = match ex.recorder.take() {
        Some(r) => Some(r.finish()?),
        None => None,
    };
    let backend_errors = ex.backend_errors.clone();
    Ok(DaemonExit { ticks: k, reason, record, stats: ex.stats, warnings, depth_images, work: work_hist, wake: wake_hist, backend_errors })
}

impl Executor {
    /// The tick the backend is at (the next sensor frame's stamp).
    pub fn backend_tick(&mut self) -> u64 {
        self.stats.ticks
    }
}

/// Door perception beside the wall-clock loop: two preallocated image buffers circulate
/// between the loop (which copies an image in) and the worker (which detects and returns
/// the buffer with the result).
struct PerceptionWorker {
    free: std::sync::mpsc::Receiver<Box<edan_hw::DepthImage>>,
    work: std::sync::mpsc::SyncSender<Box<edan_hw::DepthImage>>,
    results: std::sync::mpsc::Receiver<Result<edan_control::DoorDetection, String>>,
}

impl PerceptionWorker {
    fn start(cfg: edan_control::PerceptionConfig) -> PerceptionWorker {
        let (free_tx, free) = std::sync::mpsc::sync_channel(2);
        let (work, work_rx) = std::sync::mpsc::sync_channel::<Box<edan_hw::DepthImage>>(2);
        let (res_tx, results) = std::sync::mpsc::sync_channel(2);
        for _ in 0..2 {
            let _ = free_tx.send(edan_hw::DepthImage::boxed());
        }
        std::thread::Builder::new()
            .name("edan-perception".into())
            .spawn(move || {
                for img in work_rx {
                    let r = crate::executor::detect_in(&img, &cfg);
                    if res_tx.send(r).is_err() || free_tx.send(img).is_err() {
                        break;
                    }
                }
            })
            .ok();
        PerceptionWorker { free, work, results }
    }

    /// Copy `img` to the worker; false when no buffer is free (then nothing is sent).
    fn submit(&self, img: &edan_hw::DepthImage) -> bool {
        match self.free.try_recv() {
            Ok(mut buf) => {
                buf.stamp = img.stamp;
                buf.width = img.width;
                buf.height = img.height;
                buf.intrinsics = img.intrinsics;
                buf.x_camera_in_chair = img.x_camera_in_chair;
                let n = (img.width as usize * img.height as usize).min(buf.depth_m.len());
                buf.depth_m[..n].copy_from_slice(&img.depth_m[..n]);
                self.work.try_send(buf).is_ok()
            }
            Err(_) => false,
        }
    }

    /// A finished detection, if one is ready.
    fn poll(&self) -> Option<Result<edan_control::DoorDetection, String>> {
        self.results.try_recv().ok()
    }
}
