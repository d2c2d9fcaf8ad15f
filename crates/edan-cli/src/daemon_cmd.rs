//! `edan daemon`: configuration, signals, the backend, and the run. The daemon itself
//! (edan-runtime) knows no backend; this is where one is chosen and built.

use anyhow::{Result, anyhow};
use edan_runtime::Controller;
use edan_runtime::config::{EdanConfig, default_config_path, valid_namespace};
use edan_runtime::daemon::{self, DaemonExit, DaemonOptions};
use edan_runtime::loopback::LoopbackBackend;
use edan_runtime::record::{Format, RunInfo};
use edan_scenario::sim_backend::SimBackend;
use edan_scenario::sim_process::SimProcessBackend;
use edan_scenario::world_view::SceneView;
use edan_sim::scene::Scene;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

static STOP: AtomicBool = AtomicBool::new(false);

extern "C" fn on_signal(_: libc::c_int) {
    STOP.store(true, Ordering::SeqCst);
}

fn install_signal_handlers() {
    // SAFETY: the handler only stores to an atomic, which is async-signal-safe.
    unsafe {
        libc::signal(libc::SIGINT, on_signal as *const () as libc::sighandler_t);
        libc::signal(libc::SIGTERM, on_signal as *const () as libc::sighandler_t);
    }
}

/// The daemon's backend.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Backend {
    /// The simulator in the daemon's process.
    Sim,
    /// The simulator in its own process (`edan sim serve`).
    SimProcess,
    /// Commands echoed as states.
    Loopback,
}

impl Backend {
    fn name(self) -> &'static str {
        match self {
            Backend::Sim => "sim",
            Backend::SimProcess => "sim-process",
            Backend::Loopback => "loopback",
        }
    }
}

/// The simulated world's scene: `--scene`, else the configuration's `[backend.sim] scene`
/// (relative to the configuration file); errors name the key.
fn scene_path(cfg: &EdanConfig, scene: Option<PathBuf>) -> Result<PathBuf> {
    if let Some(s) = scene {
        return Ok(s);
    }
    let key = cfg.backend_table("sim").and_then(|t| t.get("scene"));
    match key {
        Some(toml::Value::String(s)) => Ok(cfg.dir.join(s)),
        Some(v) => Err(anyhow!("{}: backend.sim.scene = {v}: expected a file name", cfg.name())),
        None => Err(anyhow!("{}: no backend.sim.scene (the simulated world) and no --scene given", cfg.name())),
    }
}

/// The scene, checked against the daemon's period; its text for the recording.
fn load_scene(cfg: &EdanConfig, path: &std::path::Path) -> Result<(Scene, String)> {
    let text =
        std::fs::read_to_string(path).map_err(|e| anyhow!("{}: backend.sim.scene (or --scene): {}: {e}", cfg.name(), path.display()))?;
    let scene = Scene::load(path).map_err(|e| anyhow!("{e}"))?;
    if (scene.sim.dt * 1e9).round() as u64 != cfg.daemon.period_ns {
        return Err(anyhow!("{}: sim.dt = {} s differs from daemon.period_ns = {} ns", path.display(), scene.sim.dt, cfg.daemon.period_ns));
    }
    Ok((scene, text))
}

/// Where the daemon's messages go: `--record`, `--foxglove`, `--ros2`.
pub struct Out {
    /// The recording.
    pub record: Option<PathBuf>,
    /// The live view's address.
    pub foxglove: Option<String>,
    /// Record (and serve) in ROS 2 form.
    pub ros2: bool,
}

#[allow(clippy::too_many_arguments)]
pub fn daemon(
    config: Option<PathBuf>,
    namespace: Option<String>,
    backend: Backend,
    scene: Option<PathBuf>,
    out: Out,
    realtime: bool,
    pace: f64,
    max_ticks: Option<u64>,
    seed: Option<u64>,
    faults: Option<PathBuf>,
) -> Result<ExitCode> {
    let Out { record, foxglove, ros2 } = out;
    let path = match config {
        Some(p) => p,
        None => default_config_path()?,
    };
    let mut cfg = EdanConfig::load(&path).map_err(|e| anyhow!("{e}"))?;
    if let Some(ns) = namespace {
        if !valid_namespace(&ns) {
            return Err(anyhow!("--namespace {ns:?}: expected 1-32 characters of A-Z a-z 0-9 _ -"));
        }
        cfg.daemon.namespace = ns;
    }
    if !(pace.is_finite() && pace >= 0.0) {
        return Err(anyhow!("--pace {pace}: expected a factor ≥ 0 (0: as fast as possible)"));
    }
    if faults.is_some() && backend != Backend::Sim {
        return Err(anyhow!("--faults: only with the in-process simulator (--backend sim)"));
    }
    if backend == Backend::Loopback && (scene.is_some() || seed.is_some()) {
        return Err(anyhow!("--scene and --seed are the simulator's: the loopback backend has no world"));
    }
    let faults = match &faults {
        Some(f) => Some(edan_sim::faults::FaultFile::load(f, cfg.dt()).map_err(|e| anyhow!("--faults {e}"))?),
        None => None,
    };
    let live = match &foxglove {
        Some(a) => {
            let l = edan_runtime::live::Live::start(a, &format!("edan {}", cfg.daemon.namespace)).map_err(|e| anyhow!("{e}"))?;
            eprintln!("edan daemon: live view on ws://{} (Foxglove: Open connection, Foxglove WebSocket)", l.addr);
            Some(l)
        }
        None => None,
    };
    install_signal_handlers();
    let ns = cfg.daemon.namespace.clone();
    eprintln!(
        "edan daemon: namespace '{ns}', {} clock{}, backend {}, pid {}",
        if realtime { "wall" } else { "lockstep" },
        if !realtime && pace != 1.0 { format!(" at pace {pace}") } else { String::new() },
        backend.name(),
        std::process::id()
    );
    let mut opts = DaemonOptions {
        config: cfg.clone(),
        record,
        realtime,
        pace,
        max_ticks,
        run_info: RunInfo { backend: backend.name().into(), ..Default::default() },
        live,
        format: if ros2 { Format::Ros2 } else { Format::Edan },
    };
    let exit = match backend {
        Backend::Loopback => {
            let (urdf, _) = cfg.read_urdf().map_err(|e| anyhow!("{e}"))?;
            let ctl = Controller::from_config(&cfg, &urdf, &cfg.urdf_name()).map_err(|e| anyhow!("{e}"))?;
            let be = LoopbackBackend::from_config(&cfg, ctl.platform_params()).map_err(|e| anyhow!("{e}"))?;
            daemon::run(opts, be, None, None, &STOP)
        }
        Backend::Sim | Backend::SimProcess => {
            let scene_path = scene_path(&cfg, scene)?;
            let (scene, scene_text) = load_scene(&cfg, &scene_path)?;
            let seed = seed.unwrap_or(scene.sim.seed);
            opts.run_info.seed = seed;
            opts.run_info.scene_toml = scene_text;
            opts.run_info.scene_path = scene_path.display().to_string();
            let view = Box::new(SceneView::new(&scene));
            if backend == Backend::Sim {
                let mut be = SimBackend::new(scene, seed).map_err(|e| anyhow!("{e}"))?;
                if let Some(f) = faults {
                    be.robot.faults = f;
                }
                daemon::run(opts, be, Some(SimBackend::ground_truth), Some(view), &STOP)
            } else {
                if let Some(pid) =
                    edan_runtime::services::alive(&ns, edan_runtime::services::DAEMON_NODE).map_err(|e| anyhow!("{e}"))?.first()
                {
                    return Err(anyhow!("{}", edan_runtime::Error::AlreadyRunning { namespace: ns.clone(), pid: *pid }));
                }
                let be = if edan_runtime::services::alive(&ns, edan_runtime::services::SIM_NODE).map_err(|e| anyhow!("{e}"))?.is_empty() {
                    SimProcessBackend::spawn(&std::env::current_exe()?, &ns, &scene_path, seed, None)
                } else {
                    SimProcessBackend::connect(&ns, None)
                }
                .map_err(|e| anyhow!("{e}"))?;
                daemon::run(opts, be, Some(SimProcessBackend::ground_truth), Some(view), &STOP)
            }
        }
    };
    let _ = edan_runtime::services::cleanup_namespace(&ns);
    report_exit(&exit.map_err(|e| anyhow!("{e}"))?);
    Ok(ExitCode::SUCCESS)
}

fn report_exit(exit: &DaemonExit) {
    eprintln!(
        "edan daemon: stopped ({}) after {} ticks; max tick {:.1} µs, deadline misses {}, record drops {}",
        exit.reason,
        exit.ticks,
        exit.stats.max_ns as f64 * 1e-3,
        exit.stats.deadline_misses,
        exit.stats.record_drops
    );
    if exit.backend_errors.0 > 0 {
        eprintln!(
            "  warning: the backend failed {} times (the robot was held safe); the last: {}",
            exit.backend_errors.0, exit.backend_errors.1
        );
    }
    if exit.depth_images > 0 {
        eprintln!("  depth images published: {}", exit.depth_images);
    }
    eprintln!("  tick work (read to write): {} over {} ticks", exit.work.summary(), exit.work.count());
    if exit.wake.count() > 0 {
        eprintln!("  wake-up lateness: {}", exit.wake.summary());
    }
    if let Some(r) = exit.record.as_ref().filter(|r| !r.path.as_os_str().is_empty()) {
        eprintln!("recorded {} ({} ticks)", r.path.display(), r.ticks);
    }
}

/// `edan sim serve`.
pub fn serve(ns: &str, scene: Option<PathBuf>, seed: Option<u64>, scenario: Option<PathBuf>) -> Result<ExitCode> {
    if !valid_namespace(ns) {
        return Err(anyhow!("--namespace {ns:?}: expected 1-32 characters of A-Z a-z 0-9 _ -"));
    }
    let sc = match &scenario {
        Some(p) => Some(edan_scenario::LoadedScenario::load(p).map_err(|e| anyhow!("{e}"))?),
        None => None,
    };
    let scene_path = match scene {
        Some(s) => s,
        None => scene_path(&EdanConfig::load(default_config_path()?).map_err(|e| anyhow!("{e}"))?, None)?,
    };
    let scene = Scene::load(&scene_path).map_err(|e| anyhow!("{e}"))?;
    let seed = seed.unwrap_or(scene.sim.seed);
    install_signal_handlers();
    let ticks = edan_scenario::sim_process::serve(ns, scene, seed, sc.as_ref(), &STOP);
    let _ = edan_runtime::services::cleanup_namespace(ns);
    let ticks = ticks.map_err(|e| anyhow!("{e}"))?;
    eprintln!("edan sim serve: namespace '{ns}' stopped after {ticks} ticks");
    Ok(ExitCode::SUCCESS)
}
