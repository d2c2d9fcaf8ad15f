//! `edan sim run`, `edan replay`, `edan report`: runs and recordings, no daemon needed.

use anyhow::{Result, anyhow};
use edan_runtime::replay;
use edan_scenario::scenario::{self, LoadedScenario};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

fn num(x: f64) -> Value {
    if x.is_finite() { json!(x) } else { Value::Null }
}

fn metrics_json(m: &BTreeMap<String, f64>) -> Value {
    Value::Object(m.iter().map(|(k, v)| (k.clone(), num(*v))).collect())
}

/// A progress bar on stderr when it is a terminal.
fn bar(label: &str) -> impl FnMut(f64) {
    let tty = std::io::stderr().is_terminal();
    let label = label.to_string();
    move |f: f64| {
        if tty {
            let n = (f * 40.0).round() as usize;
            eprint!("\r{label} [{}{}] {:3.0}%", "#".repeat(n), " ".repeat(40 - n.min(40)), f * 100.0);
            if f >= 1.0 {
                eprintln!();
            }
            let _ = std::io::stderr().flush();
        }
    }
}

/// `--ros2`, `--foxglove` and `--pace` of a scenario run.
#[derive(clap::Args)]
pub struct View {
    /// Record in ROS 2 form: rosbag2's MCAP profile, every channel CDR with its ROS 2
    /// definition (tf2_msgs, sensor_msgs, foxglove_msgs, and edan_msgs: `edan msgs`), so
    /// `ros2 bag` and rosbag2 readers open the file; edan reads both forms.
    #[arg(long)]
    pub ros2: bool,
    /// Serve the live view (Foxglove's WebSocket protocol: the recording's channels while
    /// the run goes) on HOST:PORT; port 0 picks a free one, printed at start. Paces the
    /// run at real time unless --pace says otherwise.
    #[arg(long, value_name = "HOST:PORT", num_args = 0..=1, default_missing_value = "127.0.0.1:8765")]
    pub foxglove: Option<String>,
    /// Pace relative to real time (0: as fast as possible, the default without --foxglove).
    #[arg(long, allow_negative_numbers = true)]
    pub pace: Option<f64>,
}

impl View {
    /// The run's output: `record` in the asked format, the live view started.
    fn output(self, record: Option<PathBuf>, who: &str) -> Result<scenario::RunOutput> {
        let pace = match self.pace {
            Some(p) if !(p.is_finite() && p >= 0.0) => return Err(anyhow!("--pace {p}: expected a factor ≥ 0 (0: as fast as possible)")),
            Some(p) => p,
            None if self.foxglove.is_some() => 1.0,
            None => 0.0,
        };
        let live = match &self.foxglove {
            Some(a) => {
                let l = edan_runtime::live::Live::start(a, &format!("edan {who}")).map_err(|e| anyhow!("{e}"))?;
                eprintln!("{who}: live view on ws://{} (Foxglove: Open connection, Foxglove WebSocket)", l.addr);
                Some(l)
            }
            None => None,
        };
        let format = if self.ros2 { edan_runtime::record::Format::Ros2 } else { edan_runtime::record::Format::Edan };
        Ok(scenario::RunOutput { record, format, live, pace })
    }
}

pub fn sim_run(
    path: &Path,
    seed: Option<u64>,
    record: Option<PathBuf>,
    no_record: bool,
    view: View,
    as_json: bool,
    sim_process: bool,
) -> Result<ExitCode> {
    let sc = LoadedScenario::load(path).map_err(|e| anyhow!("{e}"))?;
    let record = if no_record { None } else { Some(record.unwrap_or_else(|| PathBuf::from(format!("{}.mcap", sc.scenario.name)))) };
    let at = if sim_process {
        let exe = std::env::current_exe()?;
        scenario::SimLocation::Process { exe, ns: format!("run{}", std::process::id()) }
    } else {
        scenario::SimLocation::InProcess
    };
    let output = view.output(record.clone(), "sim run")?;
    let out = scenario::run_observed(&sc, seed, output, &at, &mut bar(&sc.scenario.name), &mut |_, _| {});
    if let scenario::SimLocation::Process { ns, .. } = &at {
        // The simulator process leaves when the runner's node is gone; then clean up.
        for _ in 0..50 {
            if edan_runtime::services::alive(ns, edan_runtime::services::SIM_NODE).map(|v| v.is_empty()).unwrap_or(true) {
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(20));
        }
        let _ = edan_runtime::services::cleanup_namespace(ns);
    }
    let out = out.map_err(|e| anyhow!("{e}"))?;
    let sim_secs = out.ticks as f64 * sc.config.dt();
    if as_json {
        let checks: Vec<_> = out
            .checks
            .iter()
            .map(|c| json!({"metric": c.metric, "value": num(c.value), "min": c.min, "max": c.max, "passed": c.passed}))
            .collect();
        let v = json!({
            "scenario": out.name,
            "seed": out.seed,
            "ticks": out.ticks,
            "passed": out.passed,
            "metrics": metrics_json(&out.metrics),
            "checks": checks,
            "record": record.as_ref().map(|p| p.display().to_string()),
            "wall_secs": out.wall_secs,
            "real_time_factor": sim_secs / out.wall_secs,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "scenario {} (seed {}): {} ticks, {:.1} s simulated in {:.1} s ({:.1}x real time)",
            out.name,
            out.seed,
            out.ticks,
            sim_secs,
            out.wall_secs,
            sim_secs / out.wall_secs
        );
        for c in &out.checks {
            let b = match (c.min, c.max) {
                (Some(a), Some(b)) => format!("in [{a}, {b}]"),
                (Some(a), None) => format!(">= {a}"),
                (None, Some(b)) => format!("<= {b}"),
                _ => String::new(),
            };
            println!("  {} {:<26} {:>12.5} {}", if c.passed { "ok  " } else { "FAIL" }, c.metric, c.value, b);
        }
        if let Some(r) = &out.record {
            println!("  recorded {} ({} ticks)", r.path.display(), r.ticks);
        }
        println!("{}", if out.passed { "PASSED" } else { "FAILED" });
    }
    Ok(if out.passed { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// The packaged door scenario (`edan demo`).
pub fn demo_scenario() -> Result<PathBuf> {
    Ok(edan_model::assets::path("scenarios/door.toml")?)
}

/// `edan demo`: the door task of the paper in the simulator, with a progress bar, a readable
/// summary and the recording.
pub fn demo(scenario_path: Option<PathBuf>, seed: Option<u64>, record: Option<PathBuf>, view: View, as_json: bool) -> Result<ExitCode> {
    let path = match scenario_path {
        Some(p) => p,
        None => demo_scenario()?,
    };
    let path = std::fs::canonicalize(&path).unwrap_or(path);
    let sc = LoadedScenario::load(&path).map_err(|e| anyhow!("{e}"))?;
    let record = record.unwrap_or_else(|| PathBuf::from(format!("{}.mcap", sc.scenario.name)));
    if !as_json {
        println!("edan demo: {} ({})", sc.scenario.description, path.display());
        println!("  the simulated EDAN before a closed, latched door; the scripted user starts the door task and");
        println!("  gives 3D commands as the task asks (toward the handle, down on the lever, forward)");
    }
    let output = view.output(Some(record.clone()), "demo")?;
    let out = scenario::run_observed(&sc, seed, output, &scenario::SimLocation::InProcess, &mut bar("door"), &mut |_, _| {})
        .map_err(|e| anyhow!("{e}"))?;
    let m = &out.metrics;
    let sim_secs = out.ticks as f64 * sc.config.dt();
    if as_json {
        let phases: Vec<_> = out.phases.iter().map(|(t, task, s)| json!({"t": t, "task": task, "state": s})).collect();
        let v = json!({
            "scenario": out.name,
            "seed": out.seed,
            "passed": out.passed,
            "phases": phases,
            "metrics": metrics_json(m),
            "record": record.display().to_string(),
            "real_time_factor": sim_secs / out.wall_secs,
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(if out.passed { ExitCode::SUCCESS } else { ExitCode::from(1) });
    }
    println!("\nphases (simulated time):");
    for (i, (t, _, s)) in out.phases.iter().enumerate() {
        let next = out.phases.get(i + 1).map(|p| p.0);
        let len = next.map(|n| format!("{:5.1} s", n - t)).unwrap_or_else(|| "    end".into());
        println!("  {t:6.2} s  {s:<10} {len}");
    }
    let g = |k: &str| m.get(k).copied().unwrap_or(f64::NAN);
    let result = match (g("task_success") == 1.0, g("door_latched_final") == 1.0) {
        (true, true) => "through the door, and the door closed and latched behind",
        (true, false) => "the task ended, but the door is not latched",
        _ => "the task did not succeed",
    };
    println!("\nresult: {result}");
    println!("  task time            {:6.1} s", g("task_time_s"));
    println!("  door opened to       {:6.1}°", g("door_angle_max_rad").to_degrees());
    println!("  chair past the door  {:6.2} m (C, the drive-axle midpoint, beyond the door's plane)", g("chair_past_door_m"));
    println!("  chair travelled      {:6.2} m", g("chair_path_m"));
    println!(
        "  arm–user distance ≥  {:6.2} m (the person in the seat, ground truth; the controller's own estimate {:.2} m), contact {:.1} N",
        g("min_arm_user_distance_m"),
        g("min_user_distance_m"),
        g("max_user_contact_force_n")
    );
    println!("  contact arm–chair    {:6.1} N peak", g("max_chair_contact_force_n"));
    println!("  hand–handle force    {:6.1} N peak, torque {:.1} N·m (across the lever)", g("max_hand_force_n"), g("max_hand_torque_nm"));
    println!("  contact robot–frame  {:6.1} N peak (walls, door frame)", g("max_frame_contact_force_n"));
    println!(
        "  contact robot–door   {:6.1} N peak, 10 ms mean: hand {:.1} N (lever, pushing it shut), rest of the robot {:.1} N",
        g("max_door_contact_force_n"),
        g("max_hand_leaf_force_10ms_n"),
        g("max_body_leaf_force_10ms_n")
    );
    println!("  odometry error       {:6.3} m at the end", g("odometry_error_m"));
    println!("  faults               {}", if g("fault") == 0.0 { "none".to_string() } else { format!("code {}", g("fault")) });
    if g("contact_stop_joint") == edan_runtime::messages::CONTACT_STOP_CHAIR as f64 {
        println!(
            "  contact stop         at {:.2} s: the chair was held by something (it slowed, falling behind its command)",
            g("contact_stop_time_s")
        );
    } else if g("contact_stop_joint") > 0.0 {
        println!(
            "  contact stop         at {:.2} s: an unexpected contact (joint {}'s residual beyond what the state expects) stopped the robot",
            g("contact_stop_time_s"),
            g("contact_stop_joint") - 1.0
        );
    }
    if out.perception_failures.0 > 0 {
        println!("  perception failures  {} (last: {})", out.perception_failures.0, out.perception_failures.1);
    }
    println!(
        "\n{:.1} s simulated in {:.1} s ({:.1}x real time); recorded {}",
        sim_secs,
        out.wall_secs,
        sim_secs / out.wall_secs,
        record.display()
    );
    println!("  inspect: edan report {0}  ·  edan replay {0} --verify  ·  Foxglove Studio (/tf, /scene)", record.display());
    for c in out.checks.iter().filter(|c| !c.passed) {
        println!("  FAIL {} = {:.4} (bounds {:?}..{:?})", c.metric, c.value, c.min, c.max);
    }
    Ok(if out.passed { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// A variation's cells in the sweep's table (run, seed, door shift, yaw, noise, hinge, closer).
fn variation_cells(v: &edan_scenario::sweep::Variation) -> String {
    format!(
        "  {:3}  {:4}  {:+.3}  {:+.3}  {:+5.1}  {:.4}    {:.2}       {:5.1}   {:.3}  {:.3}",
        v.index,
        v.seed,
        v.shift[0],
        v.shift[1],
        v.yaw.to_degrees(),
        v.noise_at_1m,
        v.hinge_friction,
        v.closer_torque,
        v.width,
        v.handle_height
    )
}

/// Which variations of a sweep run: one (`only`), one shard `(i, n)`, or all; `list` prints
/// them instead of running them.
pub struct SweepPick {
    pub only: Option<u32>,
    pub shard: Option<(u32, u32)>,
    pub list: bool,
    pub plants: bool,
    pub calibrate: bool,
}

/// The median of `v` (NaN when empty).
fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { 0.5 * (v[n / 2 - 1] + v[n / 2]) }
}

/// `edan plants`: a scenario over seeded plants the controller does not know.
pub fn plants(path: &Path, runs: u32, seed: u64, jobs: usize, calibrate: bool, as_json: bool) -> Result<ExitCode> {
    use edan_scenario::sweep::{Ranges, sweep_indices};
    if runs == 0 || runs > 10_000 {
        eprintln!("error: --runs {runs}: expected 1..=10000");
        return Ok(ExitCode::from(2));
    }
    let sc = LoadedScenario::load(path).map_err(|e| anyhow!("{e}"))?;
    let typical = sc.scene.plant.is_nominal();
    let r = Ranges { vary_door: false, plants: true, calibrate, ..Ranges::default() };
    let indices: Vec<u32> = (0..runs).collect();
    let tty = std::io::stderr().is_terminal();
    let t0 = std::time::Instant::now();
    let res = sweep_indices(&sc, &indices, seed, &r, jobs.max(1), None, &|done, n| {
        if tty {
            eprint!("\rplants: {done}/{n} runs");
            let _ = std::io::stderr().flush();
        }
    });
    if tty {
        eprintln!();
    }
    // The plant each run had (drawn again from the same table and seed: ground truth).
    let table = if typical { edan_sim::plant::PlantConfig::typical() } else { sc.scene.plant.clone() };
    let plant_of = |seed: u64| table.draw(seed);
    let passed = res.iter().filter(|x| x.outcome.as_ref().map(|o| o.passed).unwrap_or(false)).count();
    // Per expectation: the median and the worst (toward the bound it has).
    let mut summary = Vec::new();
    for e in &sc.scenario.expect {
        let mut vals: Vec<f64> = res
            .iter()
            .filter_map(|x| x.outcome.as_ref().ok().and_then(|o| o.metrics.get(&e.metric).copied()))
            .filter(|v| v.is_finite())
            .collect();
        let worst =
            if e.max.is_some() { vals.iter().copied().fold(f64::NAN, f64::max) } else { vals.iter().copied().fold(f64::NAN, f64::min) };
        let ok = res
            .iter()
            .filter(|x| x.outcome.as_ref().ok().and_then(|o| o.checks.iter().find(|c| c.metric == e.metric)).is_some_and(|c| c.passed))
            .count();
        summary.push((e.metric.clone(), median(&mut vals), worst, e.min, e.max, ok));
    }
    if as_json {
        let rows: Vec<_> = res
            .iter()
            .map(|x| {
                let p = plant_of(x.variation.seed);
                let (passed, metrics, error) = match &x.outcome {
                    Ok(o) => (o.passed, metrics_json(&o.metrics), Value::Null),
                    Err(e) => (false, Value::Null, json!(e.to_string())),
                };
                json!({"index": x.variation.index, "seed": x.variation.seed, "passed": passed, "metrics": metrics, "error": error,
                       "plant": {"link_mass": p.link_mass, "payload_kg": p.payload, "joint_friction": p.joint_friction,
                                 "torque_offset": p.torque_offset, "torque_scale": p.torque_scale, "wheel_radius": p.wheel_radius,
                                 "track": p.track, "power_gain": p.power_gain, "power_ramp": p.power_ramp, "chair_map": p.chair_map}})
            })
            .collect();
        let sum: Vec<_> = summary
            .iter()
            .map(|(m, med, worst, lo, hi, ok)| json!({"metric": m, "median": num(*med), "worst": num(*worst), "min": lo, "max": hi, "passed": ok}))
            .collect();
        let v = json!({"scenario": sc.scenario.name, "runs": runs, "passed": passed, "plant_table": if typical { "typical" } else { "scene" }, "calibrated": calibrate,
                       "wall_secs": t0.elapsed().as_secs_f64(), "summary": sum, "results": rows});
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "scenario {} on {runs} plants (seeds {seed}..{}; {}){}:",
            sc.scenario.name,
            seed + runs as u64 - 1,
            if typical { "the typical spread of a built EDAN" } else { "the scene's [plant] ranges" },
            if calibrate { ", each calibrated first" } else { "" }
        );
        println!("  run  seed  wheel r/l       track   gain lo/hi   result");
        for x in &res {
            let p = plant_of(x.variation.seed);
            let verdict = match &x.outcome {
                Ok(o) if o.passed => "ok".to_string(),
                Ok(o) => {
                    format!("FAIL {}", o.checks.iter().filter(|c| !c.passed).map(|c| c.metric.as_str()).collect::<Vec<_>>().join(", "))
                }
                Err(e) => format!("ERROR {e}"),
            };
            println!(
                "  {:3}  {:4}  {:.4}/{:.4}  {:.4}  {:.3}/{:.3}  {verdict}",
                x.variation.index, x.variation.seed, p.wheel_radius[0], p.wheel_radius[1], p.track, p.power_gain[0], p.power_gain[1]
            );
        }
        println!("  {:<30} {:>12} {:>12}  bound        passed", "expectation", "median", "worst");
        for (m, med, worst, lo, hi, ok) in &summary {
            let b = match (lo, hi) {
                (Some(a), Some(b)) => format!("[{a}, {b}]"),
                (Some(a), None) => format!(">= {a}"),
                (None, Some(b)) => format!("<= {b}"),
                _ => String::new(),
            };
            println!("  {m:<30} {med:>12.5} {worst:>12.5}  {b:<12} {ok}/{runs}");
        }
        println!("{passed}/{runs} plants passed, {:.0} s wall on {} threads", t0.elapsed().as_secs_f64(), jobs.max(1));
    }
    Ok(if passed == runs as usize { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// `edan sweep`: the door task over seeded variations of the door and its sensors.
pub fn sweep(
    scenario_path: Option<PathBuf>,
    runs: u32,
    seed: u64,
    jobs: usize,
    pick: SweepPick,
    record: Option<PathBuf>,
    closer_share: f64,
    as_json: bool,
) -> Result<ExitCode> {
    use edan_scenario::sweep::{Ranges, sweep_indices};
    let path = match scenario_path {
        Some(p) => p,
        None => demo_scenario()?,
    };
    let sc = LoadedScenario::load(&path).map_err(|e| anyhow!("{e}"))?;
    if runs == 0 || runs > 10_000 {
        eprintln!("error: --runs {runs}: expected 1..=10000");
        return Ok(ExitCode::from(2));
    }
    if let Some(i) = pick.only.filter(|&i| i >= runs) {
        eprintln!("error: --only {i}: expected an index below --runs ({runs})");
        return Ok(ExitCode::from(2));
    }
    if let Some(d) = &record {
        std::fs::create_dir_all(d).map_err(|e| anyhow!("--record {}: {e}", d.display()))?;
    }
    let indices: Vec<u32> = match (pick.only, pick.shard) {
        (Some(i), _) => vec![i],
        (None, Some((i, n))) => (0..runs).filter(|k| k % n == i).collect(),
        (None, None) => (0..runs).collect(),
    };
    let shard = pick.shard.map(|(i, n)| format!("{i}/{n}"));
    if indices.is_empty() {
        eprintln!("error: --shard {}: no variation of --runs {runs} falls in it", shard.unwrap_or_default());
        return Ok(ExitCode::from(2));
    }
    let runs = indices.len() as u32;
    if !(0.0..=1.0).contains(&closer_share) {
        eprintln!("error: --closer-share {closer_share}: expected a share from 0 to 1");
        return Ok(ExitCode::from(2));
    }
    let r = Ranges { closer_share, plants: pick.plants, calibrate: pick.calibrate, ..Ranges::default() };
    let variation_json = |v: &edan_scenario::sweep::Variation| {
        json!({"index": v.index, "seed": v.seed, "shift": v.shift, "yaw_rad": v.yaw, "noise_at_1m": v.noise_at_1m,
               "hinge_friction": v.hinge_friction, "closer_torque": v.closer_torque, "width": v.width,
               "handle_height": v.handle_height})
    };
    if pick.list {
        let vs: Vec<_> = indices.iter().map(|&i| edan_scenario::sweep::Variation::draw(i, seed, &r)).collect();
        if as_json {
            let rows: Vec<_> = vs.iter().map(variation_json).collect();
            println!("{}", serde_json::to_string_pretty(&json!({"scenario": sc.scenario.name, "shard": shard, "variations": rows}))?);
        } else {
            println!("  run  seed  farther   left    yaw°  noise@1m  hinge N·m  closer N·m  width  handle");
            for v in &vs {
                println!("{}", variation_cells(v));
            }
        }
        return Ok(ExitCode::SUCCESS);
    }
    let tty = std::io::stderr().is_terminal();
    let t0 = std::time::Instant::now();
    let res = sweep_indices(&sc, &indices, seed, &r, jobs.max(1), record.as_deref(), &|done, n| {
        if tty {
            eprint!("\rsweep: {done}/{n} runs");
            let _ = std::io::stderr().flush();
        }
    });
    if tty {
        eprintln!();
    }
    let ok = |o: &scenario::RunOutcome| o.passed;
    let passed = res.iter().filter(|x| x.outcome.as_ref().map(ok).unwrap_or(false)).count();
    let times: Vec<f64> = res.iter().filter_map(|x| x.outcome.as_ref().ok().filter(|o| ok(o)).map(|o| o.metrics["task_time_s"])).collect();
    let mean = if times.is_empty() { f64::NAN } else { times.iter().sum::<f64>() / times.len() as f64 };
    let rate = passed as f64 / runs as f64;
    if as_json {
        let rows: Vec<_> = res
            .iter()
            .map(|x| {
                let v = &x.variation;
                let (passed, metrics, error) = match &x.outcome {
                    Ok(o) => (o.passed, metrics_json(&o.metrics), Value::Null),
                    Err(e) => (false, Value::Null, json!(e.to_string())),
                };
                let last = x.outcome.as_ref().ok().and_then(|o| o.phases.last().map(|p| p.2.clone()));
                let mut row = variation_json(v);
                for (k, val) in [("passed", json!(passed)), ("last_state", json!(last)), ("metrics", metrics), ("error", error)] {
                    row[k] = val;
                }
                row
            })
            .collect();
        let v = json!({"scenario": sc.scenario.name, "shard": shard, "runs": runs, "passed": passed, "success_rate": rate, "mean_task_time_s": num(mean),
                       "wall_secs": t0.elapsed().as_secs_f64(), "results": rows});
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("  run  seed  farther   left    yaw°  noise@1m  hinge N·m  closer N·m  width  handle  result      task s  last state");
        for x in &res {
            let v = &x.variation;
            let (verdict, t, last) = match &x.outcome {
                Ok(o) => (
                    if o.passed { "ok" } else { "FAIL" },
                    o.metrics["task_time_s"],
                    o.phases.last().map(|p| p.2.clone()).unwrap_or_default(),
                ),
                Err(e) => ("ERROR", f64::NAN, e.to_string()),
            };
            println!("{}       {:<10}  {:6.1}  {}", variation_cells(v), verdict, t, last);
        }
        // What failed, by expectation, so that a failed run can be acted on.
        for x in &res {
            if let Ok(o) = &x.outcome {
                for c in o.checks.iter().filter(|c| !c.passed) {
                    let bound = match (c.min, c.max) {
                        (Some(lo), _) if c.value < lo || c.value.is_nan() => format!("< min {lo}"),
                        (_, Some(hi)) => format!("> max {hi}"),
                        _ => String::new(),
                    };
                    println!("  run {}: {} = {:.4} {bound}", x.variation.index, c.metric, c.value);
                }
            }
        }
        println!(
            "{passed}/{runs} succeeded ({:.0} %), mean task time {mean:.1} s, {:.0} s wall on {} threads",
            rate * 100.0,
            t0.elapsed().as_secs_f64(),
            jobs.max(1)
        );
    }
    Ok(if passed == runs as usize { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// A recording with its metadata in today's form: one made before recordings carried the
/// robot's description is converted from its recorded scene (said on stderr).
fn read_recording(path: &Path) -> Result<replay::Recording> {
    let mut rec = replay::read(path).map_err(|e| anyhow!("{e}"))?;
    if edan_scenario::legacy::is_legacy(&rec.info) {
        eprintln!(
            "note: {} predates recorded robot descriptions: its hardware description is taken from its recorded scene",
            path.display()
        );
        rec.info = edan_scenario::legacy::upgrade(&rec.info).map_err(|e| anyhow!("{e}"))?;
    }
    Ok(rec)
}

/// Exit code of `report` and `replay` on a file read only up to a cut or damage: the
/// results cover what was read.
pub const PARTIAL: u8 = 5;

/// The channels of `needed` with no message in `rec`: said (naming them and what the file
/// has) and `Some(exit 1)`, or `None` when every one is there.
fn require_channels(rec: &replay::Recording, path: &Path, needed: &[&str], what: &str, as_json: bool) -> Result<Option<ExitCode>> {
    let missing: Vec<&str> = needed.iter().copied().filter(|t| rec.counts.get(*t).copied().unwrap_or(0) == 0).collect();
    if missing.is_empty() {
        return Ok(None);
    }
    let has: Vec<&str> = rec.counts.iter().filter(|(_, n)| **n > 0).map(|(k, _)| k.as_str()).collect();
    let why = format!(
        "no messages on {} ({what} needs {}; the file has {})",
        missing.join(", "),
        needed.join(", "),
        if has.is_empty() { "none".to_string() } else { has.join(", ") }
    );
    if as_json {
        println!("{}", json!({"file": path.display().to_string(), "error": why, "missing": missing, "truncated": rec.truncated}));
    }
    eprintln!("error: {}: {why}", path.display());
    Ok(Some(ExitCode::from(1)))
}

pub fn replay(path: &Path, verify: bool, as_json: bool) -> Result<ExitCode> {
    let rec = read_recording(path)?;
    if let Some(w) = &rec.truncated {
        eprintln!("warning: {w}");
    }
    if let Some(code) = require_channels(&rec, path, &["/sensor", "/input", "/command", "/state"], "replay", as_json)? {
        return Ok(code);
    }
    let partial = if rec.truncated.is_some() { ExitCode::from(PARTIAL) } else { ExitCode::SUCCESS };
    if !verify {
        // Replay without checking: run the controller over the file and summarize.
        let r = replay::verify(&rec).map_err(|e| anyhow!("{e}"))?;
        if as_json {
            println!("{}", json!({"ticks": r.ticks, "identical": r.divergence.is_none(), "truncated": r.truncated}));
        } else {
            println!("replayed {} ticks of {}", r.ticks, path.display());
        }
        return Ok(partial);
    }
    let r = replay::verify(&rec).map_err(|e| anyhow!("{e}"))?;
    if as_json {
        let d = r
            .divergence
            .as_ref()
            .map(|d| json!({"tick": d.tick, "topic": d.topic, "field": d.field, "recorded": d.recorded, "replayed": d.replayed}));
        println!("{}", json!({"ticks": r.ticks, "identical": r.divergence.is_none(), "divergence": d, "truncated": r.truncated}));
    } else {
        match &r.divergence {
            None => println!("verified: {} ticks, every command and state identical bit for bit", r.ticks),
            Some(d) => println!(
                "DIVERGED at tick {} on {} field {}: recorded {} replayed {} ({} ticks identical before)",
                d.tick, d.topic, d.field, d.recorded, d.replayed, r.ticks
            ),
        }
    }
    Ok(if r.divergence.is_none() && r.ticks > 0 { partial } else { ExitCode::from(1) })
}

pub fn report(path: &Path, as_json: bool) -> Result<ExitCode> {
    let rec = read_recording(path)?;
    if let Some(w) = &rec.truncated {
        eprintln!("warning: {w}");
    }
    if let Some(code) = require_channels(&rec, path, &["/sensor", "/command", "/state"], "report", as_json)? {
        return Ok(code);
    }
    let m = edan_scenario::report::report(&rec);
    let channels: BTreeMap<_, _> = rec.counts.iter().map(|(k, v)| (k.clone(), *v)).collect();
    if as_json {
        println!(
            "{}",
            serde_json::to_string_pretty(&json!({
                "file": path.display().to_string(),
                "clock": rec.info.clock,
                "backend": rec.info.backend,
                "seed": rec.info.seed,
                "finished": rec.finished,
                "truncated": rec.truncated,
                "channels": channels,
                "metrics": metrics_json(&m),
            }))?
        );
    } else {
        println!(
            "{} ({} clock, backend {}, seed {}{})",
            path.display(),
            rec.info.clock,
            rec.info.backend,
            rec.info.seed,
            if rec.finished { "" } else { ", unfinished" }
        );
        println!("  channels:");
        for (k, v) in &channels {
            println!("    {k:<14} {v:>9} messages");
        }
        println!("  metrics:");
        for (k, v) in &m {
            println!("    {k:<26} {v:>12.5}");
        }
    }
    Ok(if rec.truncated.is_some() { ExitCode::from(PARTIAL) } else { ExitCode::SUCCESS })
}

/// `edan soak`: the table per simulated minute and whether it stayed flat.
pub fn soak(minutes: u64, record: Option<PathBuf>, as_json: bool) -> Result<ExitCode> {
    let tty = std::io::stderr().is_terminal();
    let t0 = std::time::Instant::now();
    let (rows, out) = edan_scenario::soak::run(minutes, None, record.as_deref(), &mut |f| {
        if tty {
            eprint!("\rsoak: {:5.1} %", 100.0 * f);
            let _ = std::io::stderr().flush();
        }
    })
    .map_err(|e| anyhow!("{e}"))?;
    if tty {
        eprintln!();
    }
    let wall = t0.elapsed().as_secs_f64();
    let first = rows.first().cloned().unwrap_or_default();
    let last = rows.last().cloned().unwrap_or_default();
    let drops = last.record_drops;
    let faults = rows.iter().filter(|r| r.fault != 0).count();
    let recorded = out.record.as_ref().map(|r| (r.ticks, r.messages.values().sum::<u64>()));
    if as_json {
        let v = json!({
            "minutes": minutes, "wall_s": wall, "passed": out.passed,
            "rows": rows.iter().map(|r| json!({"minute": r.minute, "rss_mib": r.rss_mib, "tick_mean_us": r.tick_mean_us,
                "tick_max_us": r.tick_max_us, "ticks": r.ticks, "record_drops": r.record_drops, "fault": r.fault})).collect::<Vec<_>>(),
            "recorded_ticks": recorded.map(|r| r.0), "recorded_messages": recorded.map(|r| r.1),
        });
        println!("{v}");
    } else {
        println!("minute  RSS MiB  tick mean µs  tick max µs  ticks  record drops  fault");
        for r in &rows {
            println!(
                "{:6}  {:7.1}  {:12.2}  {:11.1}  {:5}  {:12}  {:5}",
                r.minute, r.rss_mib, r.tick_mean_us, r.tick_max_us, r.ticks, r.record_drops, r.fault
            );
        }
        println!(
            "{minutes} simulated minutes in {wall:.0} s ({:.1}x real time); RSS {:.1} -> {:.1} MiB; mean tick {:.2} -> {:.2} µs; record drops {drops}; minutes with a fault {faults}",
            minutes as f64 * 60.0 / wall,
            first.rss_mib,
            last.rss_mib,
            first.tick_mean_us,
            last.tick_mean_us
        );
        if let Some((t, m)) = recorded {
            println!("recorded {t} ticks, {m} messages");
        }
    }
    Ok(if out.passed && drops == 0 { ExitCode::SUCCESS } else { ExitCode::from(1) })
}

/// `edan calibrate odometry`'s measured values.
pub struct Measured {
    pub straight_odometry: Option<f64>,
    pub straight_heading: f64,
    pub straight_floor: Option<Vec<f64>>,
    pub spin_odometry: Option<f64>,
    pub spin_floor: Option<f64>,
    /// The configuration the readings were taken with.
    pub config: Option<PathBuf>,
}

/// The scenario a calibration drives on the simulated chair: `scene` (default open_floor)
/// with `config` (default the packaged one), its script replaced by the calibration's drives;
/// with `typical_plant` a plant from the typical spread where the scene has none; the seed
/// (`seed`, else the scene's) set on the scene.
fn calibration_scenario(
    what: &str,
    scene: Option<PathBuf>,
    config: Option<PathBuf>,
    seed: Option<u64>,
    typical_plant: bool,
) -> Result<(LoadedScenario, u64)> {
    let scene = match scene {
        Some(s) => s,
        None => edan_model::assets::path("scenes/open_floor.toml")?,
    };
    let scene = std::path::absolute(&scene).unwrap_or(scene);
    let config = match config {
        Some(c) => format!("config = {:?}\n", std::path::absolute(&c).unwrap_or(c).display().to_string()),
        None => String::new(),
    };
    let text = format!("name = \"calibrate\"\ndescription = {what:?}\nscene = {:?}\n{config}duration = 1.0\n", scene.display().to_string());
    let mut sc = LoadedScenario::parse(&text, &scene).map_err(|e| anyhow!("{e}"))?;
    let seed = seed.unwrap_or(sc.scene.sim.seed);
    sc.scene.sim.seed = seed;
    if typical_plant && sc.scene.plant.is_nominal() {
        sc.scene.plant = edan_sim::plant::PlantConfig::typical();
    }
    Ok((sc, seed))
}

fn print_calibration(cal: &edan_runtime::config::OdometryCalibration, extra: Value, as_json: bool) -> Result<ExitCode> {
    if as_json {
        let mut v = json!({"wheel_radius_scale": cal.wheel_radius_scale, "track_scale": cal.track_scale, "toml": cal.to_toml()});
        if let (Some(o), Value::Object(e)) = (v.as_object_mut(), extra) {
            o.extend(e);
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("# add to the configuration (assets/edan.toml or --config):\n{}", cal.to_toml());
    }
    Ok(ExitCode::SUCCESS)
}

/// `edan calibrate odometry` from measurements taken by hand.
pub fn calibrate_measured(m: &Measured, as_json: bool) -> Result<ExitCode> {
    use edan_scenario::calibrate::{Measure, from_measures};
    let (Some(d), Some(floor), Some(so), Some(sf)) = (m.straight_odometry, m.straight_floor.as_ref(), m.spin_odometry, m.spin_floor) else {
        return Err(anyhow!("give --straight-odometry, --straight-floor X,Y, --spin-odometry and --spin-floor (or --sim)"));
    };
    if floor.len() != 2 {
        return Err(anyhow!("--straight-floor {floor:?}: expected X,Y in metres"));
    }
    for (name, v) in [("--straight-odometry", d), ("--straight-heading", m.straight_heading), ("--spin-odometry", so), ("--spin-floor", sf)]
    {
        if !v.is_finite() {
            return Err(anyhow!("{name} {v}: expected a finite number"));
        }
    }
    // The controller's track as the configuration the readings were taken with has it (its
    // URDF's, times its calibration), and that calibration, which the result composes with.
    let path = match &m.config {
        Some(p) => p.clone(),
        None => edan_runtime::config::default_config_path()?,
    };
    let cfg = edan_runtime::EdanConfig::load(&path).map_err(|e| anyhow!("{e}"))?;
    let (urdf, _) = cfg.read_urdf().map_err(|e| anyhow!("{e}"))?;
    let track = edan_runtime::Controller::from_config(&cfg, &urdf, &cfg.urdf_name()).map_err(|e| anyhow!("{e}"))?.platform_params().track;
    let straight = Measure { odometry: [d, 0.0, m.straight_heading.to_radians()], floor: [floor[0], floor[1], f64::NAN] };
    let spin = Measure { odometry: [0.0, 0.0, so.to_radians()], floor: [0.0, 0.0, sf.to_radians()] };
    let cal = from_measures(&cfg.hardware.odometry, &straight, &spin, track).map_err(|e| anyhow!("{e}"))?;
    print_calibration(&cal, json!({"track_m": track}), as_json)
}

/// `edan calibrate odometry --sim`: both runs on the simulated chair.
pub fn calibrate_sim(
    scene: Option<PathBuf>,
    config: Option<PathBuf>,
    seed: Option<u64>,
    typical_plant: bool,
    as_json: bool,
) -> Result<ExitCode> {
    let (sc, seed) = calibration_scenario("odometry calibration", scene, config, seed, typical_plant)?;
    let (cal, drives) = edan_scenario::calibrate::calibrate_in_sim(&sc, Some(seed)).map_err(|e| anyhow!("{e}"))?;
    let p = sc.scene.plant.draw(seed);
    let k = sc.scene.tyres.rolling_radius_scale;
    let names = ["straight ahead", "on the spot, left", "on the spot, right", "curve left", "curve right"];
    if !as_json {
        println!("run                  odometry x, y, θ°              floor x, y, θ°");
        for (n, d) in names.iter().zip(&drives) {
            let (o, f) = (d.measure.odometry, d.measure.floor);
            println!("{n:<20} {:7.3} {:7.3} {:8.1}     {:7.3} {:7.3} {:8.1}", o[0], o[1], o[2].to_degrees(), f[0], f[1], f[2].to_degrees());
        }
        println!(
            "the simulated chair (ground truth, for comparison): tyres {:.4} / {:.4}, track {:.4} of the URDF's",
            p.wheel_radius[0] * k,
            p.wheel_radius[1] * k,
            p.track
        );
    }
    let runs: Vec<_> =
        names.iter().zip(&drives).map(|(n, d)| json!({"run": n, "odometry": d.measure.odometry, "floor": d.measure.floor})).collect();
    let extra = json!({"seed": seed, "runs": runs,
                       "truth": {"wheel_radius_scale": [p.wheel_radius[0] * k, p.wheel_radius[1] * k], "track_scale": p.track}});
    print_calibration(&cal, extra, as_json)
}

/// `edan calibrate chair`: the input map of the simulated chair.
pub fn calibrate_chair(
    scene: Option<PathBuf>,
    config: Option<PathBuf>,
    seed: Option<u64>,
    typical_plant: bool,
    as_json: bool,
) -> Result<ExitCode> {
    let (sc, seed) = calibration_scenario("chair calibration", scene, config, seed, typical_plant)?;
    let (m, levels) = edan_scenario::chair_calibration::calibrate_in_sim(&sc, seed).map_err(|e| anyhow!("{e}"))?;
    let truth = sc.scene.plant.draw(seed).chair_map(&sc.scene.power_module.input_map);
    let was = sc.config.hardware.chair_map;
    if as_json {
        let map = |m: &edan_hw::ChairInputMap| {
            json!({"deadband": m.deadband, "shaping_exponent": m.shaping_exponent, "max_forward": m.max_forward,
                   "max_reverse": m.max_reverse, "max_turn": m.max_turn, "turn_at_max_speed": m.turn_at_max_speed})
        };
        let lv: Vec<_> = levels.iter().map(|l| json!({"u": l.u, "eta": l.eta})).collect();
        let v = json!({"seed": seed, "chair_map": map(&m), "configured": map(&was), "truth": map(&truth), "levels": lv,
                       "toml": edan_runtime::config::chair_map_toml(&m)});
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("                     identified   configured   the simulated chair (ground truth, for comparison)");
        for (k, a, b, c) in [
            ("deadband", m.deadband, was.deadband, truth.deadband),
            ("shaping_exponent", m.shaping_exponent, was.shaping_exponent, truth.shaping_exponent),
            ("max_forward", m.max_forward, was.max_forward, truth.max_forward),
            ("max_reverse", m.max_reverse, was.max_reverse, truth.max_reverse),
            ("max_turn", m.max_turn, was.max_turn, truth.max_turn),
            ("turn_at_max_speed", m.turn_at_max_speed, was.turn_at_max_speed, truth.turn_at_max_speed),
        ] {
            println!("{k:<20} {a:10.4} {b:12.4} {c:12.4}");
        }
        println!("\n# into the configuration:\n{}", edan_runtime::config::chair_map_toml(&m));
    }
    Ok(ExitCode::SUCCESS)
}
