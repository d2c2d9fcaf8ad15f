//! The daemon: the tick executor on one control thread at the configured period, its
//! iceoryx2 services (state, loop statistics, sensor and command frames, depth images; the
//! CLI's request-response and the teleop input), the recorder thread, and the two clocks:
//!
//! - lockstep (default with the simulator): tick k's command from tick k's sensor frame and
//!   the inputs taken at tick k's boundary; paced at `pace` × real time (0: as fast as
//!   possible), so nothing the controller computes depends on the machine's speed;
//! - wall clock (`realtime`): absolute deadlines with `clock_nanosleep`, SCHED_FIFO and
//!   `mlockall` when permitted (a warning when not), every deadline miss counted.
//!
//! The daemon takes its backend from its caller (a hardware driver, the simulator, the
//! loopback backend): nothing here knows which. The control thread does no file I/O and
//! no logging; requests and inputs are polled at the tick boundary without blocking.
//!
//! Start-up ([`Services::open`]), the inbox ([`requests`]), the clock ([`clock`]) and the
//! loop ([`run`]) each live in one place.

pub mod clock;
pub mod requests;

pub use clock::{Histogram, realtime_setup};

use crate::backend::Backend;
use crate::config::EdanConfig;
use crate::controller::Controller;
use crate::error::{Error, Result};
use crate::executor::{Executor, TruthFn};
use crate::messages::*;
use crate::perception::Perception;
use crate::record::{RecordSummary, Recorder, RunInfo, Sink};
use crate::services::{self, topic};
use crate::viz::WorldView;
use clock::Pacer;
use edan_hw::{CommandFrame, DepthImage, SensorFrame};
use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use requests::{Inbox, Shutdown};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};

/// How the daemon runs.
pub struct DaemonOptions {
    /// Configuration.
    pub config: EdanConfig,
    /// Record to this file.
    pub record: Option<PathBuf>,
    /// Wall-clock mode.
    pub realtime: bool,
    /// Lockstep pace (1 = real time, 0 = as fast as possible).
    pub pace: f64,
    /// Stop after this many ticks.
    pub max_ticks: Option<u64>,
    /// What the recording says of the backend (`backend`, `seed`, a simulator's scene);
    /// the daemon fills in the clock, the configuration, the URDF and the tasks.
    pub run_info: RunInfo,
    /// The live view (Foxglove's WebSocket protocol), served from the recorder's thread with
    /// the recording's channels.
    pub live: Option<crate::live::Live>,
    /// How the recording and the live view encode their channels.
    pub format: crate::record::Format,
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

/// The daemon's key file, removed when the daemon ends.
struct KeyFile(std::path::PathBuf);

impl Drop for KeyFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

/// The daemon's iceoryx2 ports and key, made at start-up and never changed while running.
pub struct Services {
    _node: Node<ipc::Service>,
    inbox: Inbox,
    state: Publisher<ipc::Service, RobotState, ()>,
    stats: Publisher<ipc::Service, LoopStats, ()>,
    /// The backend's frames, when the backend does not publish them itself.
    frames: Option<(Publisher<ipc::Service, SensorFrame, ()>, Publisher<ipc::Service, CommandFrame, ()>)>,
    depth: Option<Publisher<ipc::Service, DepthImage, ()>>,
    _key: KeyFile,
}

impl Services {
    /// Open the daemon's services on its namespace: refuse when another daemon runs there,
    /// remove what a dead one left, create the key file.
    pub fn open(cfg: &EdanConfig, publish_frames: bool, camera: bool) -> Result<Services> {
        let ns = cfg.daemon.namespace.clone();
        services::cleanup_dead(&ns)?;
        if let Some(pid) = services::alive(&ns, services::DAEMON_NODE)?.first() {
            return Err(Error::AlreadyRunning { namespace: ns, pid: *pid });
        }
        let node = services::node(&ns, services::DAEMON_NODE)?;
        let server = services::control_service(&node, &ns)?.server_builder().create().map_err(|e| Error::Ipc {
            what: format!("namespace '{ns}' is taken by another daemon (its control service has a server)"),
            cause: format!("{e:?}"),
        })?;
        let state = services::publisher::<RobotState>(&node, &ns, topic::STATE)?;
        let stats = services::publisher::<LoopStats>(&node, &ns, topic::LOOP)?;
        let input = services::subscriber::<TeleopFrame>(&node, &ns, topic::INPUT)?;
        // Only holders of this daemon's key may command it (see `access`).
        let (key_path, key) = crate::access::create_key(&ns, cfg.daemon.access_group.as_deref())?;
        let deadman_ticks = cfg.daemon.deadman_ms * 1_000_000 / cfg.daemon.period_ns;
        let inbox = Inbox::new(server, input, crate::access::Verifier::new(key), deadman_ticks);
        let frames = if publish_frames {
            Some((
                services::publisher::<SensorFrame>(&node, &ns, topic::SENSOR)?,
                services::publisher::<CommandFrame>(&node, &ns, topic::COMMAND)?,
            ))
        } else {
            None
        };
        let depth = if camera {
            Some(services::depth_service(&node, &ns)?.publisher_builder().create().map_err(|e| services::err("publisher depth", e))?)
        } else {
            None
        };
        Ok(Services { _node: node, inbox, state, stats, frames, depth, _key: KeyFile(key_path) })
    }
}

/// Run the daemon on `backend` until a shutdown request, `stop`, or `max_ticks`. `truth`
/// reads the backend's ground truth for the recording, if it has any; `world` draws the
/// world around the robot in the recording's 3D view.
pub fn run<B: Backend>(
    mut opts: DaemonOptions,
    backend: B,
    truth: Option<TruthFn<B>>,
    world: Option<Box<dyn WorldView>>,
    stop: &AtomicBool,
) -> Result<DaemonExit> {
    let cfg = &opts.config;
    let (urdf, urdf_path) = cfg.read_urdf()?;
    let ctl = Controller::from_config(cfg, &urdf, &cfg.urdf_name())?;
    let camera = backend.camera();
    let publish_frames = !backend.publishes_frames();
    let mut svc = Services::open(cfg, publish_frames, camera.is_some() && publish_frames)?;
    let info = RunInfo {
        clock: if opts.realtime { "realtime" } else { "lockstep" }.into(),
        config_toml: cfg.text.clone(),
        urdf,
        urdf_path: urdf_path.display().to_string(),
        tasks_toml: cfg.task_texts.clone(),
        ..opts.run_info.clone()
    };
    let live = opts.live.take();
    let sink = Sink { path: opts.record.clone(), live, format: opts.format };
    let recorder = if sink.is_some() {
        Some(Recorder::start_with(sink, &info, cfg.daemon.record_queue, !opts.realtime, cfg.daemon.viz_rate_hz, world)?)
    } else {
        None
    };
    let depth_record_every = camera.map_or(1, |c| ((c.rate_hz / cfg.daemon.depth_record_hz).round() as u64).max(1));
    // Wall clock: door perception (milliseconds, allocating) on its own thread, started
    // before the control thread takes its real-time priority; lockstep runs it between
    // ticks, deterministically.
    let perception = if opts.realtime && svc.depth.is_some() {
        Perception::threaded(Default::default())
    } else {
        Perception::inline(Default::default())
    };
    let mut ex = Executor::new(ctl, backend, recorder);
    ex.truth = truth;
    ex.perception = perception;
    // With a depth publisher the daemon offers every image to perception itself.
    ex.reads_camera = svc.depth.is_none();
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
    let period = cfg.daemon.period_ns;
    let mut shutdown = Shutdown { now: false, reason: "max ticks reached".into() };
    let mut consecutive_misses = 0u64;
    let mut overrun_reported = false;
    let mut depth_images = 0u64;
    let mut work_hist = Histogram::default();
    let mut wake_hist = Histogram::default();
    let mut pacer = Pacer::new(period, opts.realtime, opts.pace);
    let mut k: u64 = 0;
    loop {
        if stop.load(Ordering::Relaxed) {
            shutdown = Shutdown { now: true, reason: "signal".into() };
        }
        if opts.max_ticks.is_some_and(|m| k >= m) && !shutdown.now {
            break;
        }
        if let Some(late) = pacer.wait(k) {
            ex.stats.wake_late_ns = late;
            wake_hist.add(late);
        }
        let tick = ex.backend_tick();
        // Inputs and requests taken at this tick boundary.
        let mut events = EventFrame::default();
        svc.inbox.take_requests(&ex.ctl, tick, &mut events, &mut shutdown, &mut ex.stats.refused);
        let input = svc.inbox.take_input(tick, &mut ex.stats.refused);
        if opts.realtime && !overrun_reported && consecutive_misses >= cfg.daemon.realtime.overrun_limit {
            // Sustained overruns: the safe state, recorded as an event so replay sees it.
            overrun_reported = events.push(Event::new(EventKind::Overrun, 0));
        }
        if shutdown.now {
            // The last tick brings the robot to its safe state: chair neutral, arm held.
            events.push(Event::new(EventKind::SetMode, Mode::Hold as u8));
        }
        let work_ns = ex.tick(&mut events, Some(&input));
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
        let _ = svc.state.send_copy(ex.ctl.state);
        if let Some((sensor, command)) = &svc.frames {
            let _ = sensor.send_copy(ex.sensor);
            let _ = command.send_copy(ex.command);
        }
        if k % 10 == 0 {
            let _ = svc.stats.send_copy(ex.stats);
        }
        // The camera's image, rendered straight into shared memory (zero-copy) when ready.
        // On the wall clock the simulated camera renders only when perception needs an image:
        // a 320×240 ray-cast image takes milliseconds, which 30 Hz on the loop thread cannot
        // afford (the real camera is its own device).
        let want_image = !opts.realtime || ex.perception.wants_image(&ex.ctl);
        if let Some(p) = svc.depth.as_ref().filter(|_| want_image && ex.backend.depth_ready()) {
            if let Ok(mut sample) = p.loan_uninit() {
                // SAFETY: DepthImage is plain numbers, for which all-zero bytes are valid.
                let mut sample = unsafe {
                    std::ptr::write_bytes(sample.payload_mut().as_mut_ptr(), 0, 1);
                    sample.assume_init()
                };
                if ex.backend.read_depth(sample.payload_mut()).unwrap_or(false) {
                    ex.perception.offer(&ex.ctl, sample.payload());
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
        k += 1;
        if shutdown.now {
            break;
        }
    }
    let _ = svc.stats.send_copy(ex.stats);
    let record = match ex.recorder.take() {
        Some(r) => Some(r.finish()?),
        None => None,
    };
    Ok(DaemonExit {
        ticks: k,
        reason: shutdown.reason,
        record,
        stats: ex.stats,
        warnings,
        depth_images,
        work: work_hist,
        wake: wake_hist,
        backend_errors: ex.backend_errors.clone(),
    })
}
