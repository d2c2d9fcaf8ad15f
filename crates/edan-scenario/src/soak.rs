//! The soak: a long lockstep run of mixed modes and tasks (`edan soak`), with memory use,
//! tick work, recorded ticks and recorder drops sampled every simulated minute, to show
//! they stay flat from start to end.

use crate::scenario::{self, LoadedScenario, SimLocation};
use std::fmt::Write as _;
use std::path::Path;

/// One minute of the soak.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SoakMinute {
    /// Simulated minute (1-based).
    pub minute: u64,
    /// Resident memory at its end, MiB.
    pub rss_mib: f64,
    /// Mean and largest tick work (read to write), µs.
    pub tick_mean_us: f64,
    /// Largest.
    pub tick_max_us: f64,
    /// Ticks run in it.
    pub ticks: u64,
    /// Recorder drops so far.
    pub record_drops: u64,
    /// Latched faults seen (mode changes and estops are part of the cycle; faults are not).
    pub fault: u8,
}

/// The soak's scenario: a 60 s cycle on the open floor — manual driving, the head switch to
/// the arm, whole-body reaching, following with pushes on the hand, hold, an emergency stop
/// and its reset, a task start (no door here: it ends `no_door`) and its cancel — repeated
/// for `minutes`.
pub fn scenario_text(minutes: u64) -> String {
    let mut t = format!(
        "name = \"soak\"\ndescription = \"{minutes} simulated minutes of mixed modes and tasks\"\nscene = \"../scenes/open_floor.toml\"\nduration = {}.0\n",
        minutes * 60
    );
    let steps: [(f64, &str); 22] = [
        (0.0, "mode = \"manual-base\""),
        (0.5, "axes = [0.5, 0.3, 0.0]"),
        (8.0, "axes = [0.0, 0.0, 0.0]"),
        (9.0, "press = true"),
        (9.5, "axes = [0.0, 0.0, 0.5]"),
        (11.0, "axes = [0.0, 0.0, -0.5]"),
        (12.5, "axes = [0.0, 0.0, 0.0]"),
        (14.0, "mode = \"whole-body\""),
        (14.5, "axes = [0.6, 0.0, 0.0]"),
        (20.0, "axes = [-0.6, 0.0, 0.0]"),
        (26.0, "axes = [0.0, 0.0, 0.0]"),
        (28.0, "mode = \"following\""),
        (40.0, "mode = \"hold\""),
        (41.0, "event = \"estop\""),
        (42.0, "event = \"reset\""),
        (43.0, "event = \"task-door\""),
        (50.0, "event = \"task-cancel\""),
        (52.0, "mode = \"manual-base\""),
        (52.5, "axes = [-0.3, -0.3, 0.0]"),
        (58.0, "axes = [0.0, 0.0, 0.0]"),
        (59.0, "mode = \"hold\""),
        (59.5, "axes = [0.0, 0.0, 0.0]"),
    ];
    for m in 0..minutes {
        let t0 = (m * 60) as f64;
        for (at, what) in steps {
            let _ = write!(t, "[[script]]\nat = {:.1}\n{what}\n", t0 + at);
        }
    }
    for m in 0..minutes {
        let t0 = (m * 60) as f64;
        let _ = write!(t, "[[push]]\nfrom = {:.1}\nto = {:.1}\nforce = [30.0, 0.0, 0.0]\n", t0 + 29.0, t0 + 32.0);
        let _ = write!(t, "[[push]]\nfrom = {:.1}\nto = {:.1}\nforce = [-30.0, 0.0, 0.0]\n", t0 + 34.0, t0 + 37.0);
    }
    t.push_str("[[expect]]\nmetric = \"fault\"\nmax = 0\n");
    t
}

/// Resident set size of this process, MiB (Linux; NaN elsewhere).
pub fn rss_mib() -> f64 {
    // SAFETY: sysconf has no preconditions.
    let page = unsafe { libc::sysconf(libc::_SC_PAGESIZE) } as f64;
    std::fs::read_to_string("/proc/self/statm")
        .ok()
        .and_then(|s| s.split_whitespace().nth(1).and_then(|x| x.parse::<f64>().ok()))
        .map_or(f64::NAN, |p| p * page / (1024.0 * 1024.0))
}

/// Run the soak for `minutes`, recording to `record` if given; `progress` gets the fraction done.
pub fn run(
    minutes: u64,
    seed: Option<u64>,
    record: Option<&Path>,
    progress: &mut dyn FnMut(f64),
) -> crate::Result<(Vec<SoakMinute>, scenario::RunOutcome)> {
    if !(1..=60).contains(&minutes) {
        return Err(crate::Error::Scenario { path: "soak".into(), what: format!("--minutes {minutes}: expected 1 to 60") });
    }
    let dir =
        edan_model::assets::path("scenarios/soak.toml").map_err(|e| crate::Error::Scenario { path: "soak".into(), what: e.to_string() })?;
    let sc = LoadedScenario::parse(&scenario_text(minutes), &dir)?;
    let per_min = (60.0 / sc.config.dt()).round() as u64;
    let mut out = Vec::new();
    let mut cur = SoakMinute::default();
    let mut sum_ns = 0u64;
    let mut observe = |k: u64, ex: &edan_runtime::executor::Executor<scenario::SimHost>| {
        sum_ns += ex.stats.last_ns;
        cur.tick_max_us = cur.tick_max_us.max(ex.stats.last_ns as f64 * 1e-3);
        cur.ticks += 1;
        if (k + 1) % per_min == 0 {
            cur.minute = (k + 1) / per_min;
            cur.rss_mib = rss_mib();
            cur.tick_mean_us = sum_ns as f64 * 1e-3 / cur.ticks as f64;
            cur.record_drops = ex.recorder.as_ref().map_or(0, |r| r.drops);
            cur.fault = ex.ctl.state.fault;
            out.push(cur.clone());
            cur = SoakMinute::default();
            sum_ns = 0;
        }
    };
    let outcome = scenario::run_observed(&sc, seed, scenario::RunOutput::file(record), &SimLocation::InProcess, progress, &mut observe)?;
    Ok((out, outcome))
}
