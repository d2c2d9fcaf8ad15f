//! `edan daemon`: configuration, signals, and the run.

use anyhow::{Result, anyhow};
use edan_runtime::config::{EdanConfig, default_config_path, valid_namespace};
use edan_runtime::daemon::{self, BackendKind, DaemonOptions};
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

#[allow(clippy::too_many_arguments)]
pub fn daemon(
    config: Option<PathBuf>,
    namespace: Option<String>,
    sim_process: bool,
    scene: Option<PathBuf>,
    record: Option<PathBuf>,
    realtime: bool,
    pace: f64,
    max_ticks: Option<u64>,
    seed: Option<u64>,
    faults: Option<PathBuf>,
) -> Result<ExitCode> {
    let path = config.unwrap_or_else(default_config_path);
    let mut cfg = EdanConfig::load(&path).map_err(|e| anyhow!("{e}"))?;
    let faults = match &faults {
        Some(f) if sim_process => return Err(anyhow!("--faults {}: only with the in-process simulator (--backend sim)", f.display())),
        Some(f) => Some(edan_sim::faults::FaultFile::load(f, cfg.dt()).map_err(|e| anyhow!(e))?),
        None => None,
    };
    if let Some(ns) = namespace {
        if !valid_namespace(&ns) {
            return Err(anyhow!("--namespace {ns:?}: expected 1-32 characters of A-Z a-z 0-9 _ -"));
        }
        cfg.daemon.namespace = ns;
    }
    if !(pace.is_finite() && pace >= 0.0) {
        return Err(anyhow!("--pace {pace}: expected a factor ≥ 0 (0: as fast as possible)"));
    }
    install_signal_handlers();
    let ns = cfg.daemon.namespace.clone();
    eprintln!(
        "edan daemon: namespace '{ns}', {} clock{}, backend {}, pid {}",
        if realtime { "wall" } else { "lockstep" },
        if !realtime && pace != 1.0 { format!(" at pace {pace}") } else { String::new() },
        if sim_process { "sim-process" } else { "sim" },
        std::process::id()
    );
    let opts = DaemonOptions {
        config: cfg,
        scene,
        backend: if sim_process { BackendKind::SimProcess } else { BackendKind::Sim },
        record,
        realtime,
        pace,
        max_ticks,
        seed,
        sim_exe: std::env::current_exe().ok(),
        faults,
    };
    let exit = daemon::run(opts, &STOP);
    let _ = edan_runtime::services::cleanup_namespace(&ns);
    let exit = exit.map_err(|e| anyhow!(e))?;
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
    if let Some(r) = &exit.record {
        eprintln!("recorded {} ({} ticks)", r.path.display(), r.ticks);
    }
    Ok(ExitCode::SUCCESS)
}

/// `edan sim serve`.
pub fn serve(ns: &str, scene: Option<PathBuf>, seed: Option<u64>, scenario: Option<PathBuf>) -> Result<ExitCode> {
    if !valid_namespace(ns) {
        return Err(anyhow!("--namespace {ns:?}: expected 1-32 characters of A-Z a-z 0-9 _ -"));
    }
    let sc = match &scenario {
        Some(p) => Some(edan_runtime::scenario::LoadedScenario::load(p).map_err(|e| anyhow!(e))?),
        None => None,
    };
    let scene_path = scene.unwrap_or_else(|| default_config_path().parent().unwrap().join("scenes/door.toml"));
    let scene = edan_sim::scene::Scene::load(&scene_path).map_err(|e| anyhow!("{e}"))?;
    let seed = seed.unwrap_or(scene.sim.seed);
    install_signal_handlers();
    let ticks = edan_runtime::sim_process::serve(ns, scene, seed, sc.as_ref(), &STOP);
    let _ = edan_runtime::services::cleanup_namespace(ns);
    let ticks = ticks.map_err(|e| anyhow!(e))?;
    eprintln!("edan sim serve: namespace '{ns}' stopped after {ticks} ticks");
    Ok(ExitCode::SUCCESS)
}
