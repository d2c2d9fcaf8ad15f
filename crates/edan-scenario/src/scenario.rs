//! Scenarios (`assets/scenarios/*.toml`): a scene, the robot's configuration, a scripted
//! user (3D input, head-switch presses, mode and other requests, by time), pushes on the
//! hand, and expectations on the run's metrics. Run in lockstep as fast as possible; the
//! same scenario and seed give the same recording, bit for bit.

use crate::error::{Error, Result};
use crate::metrics::Metrics;
use crate::sim_backend::SimBackend;
use crate::sim_process::SimProcessBackend;
use edan_hw::{CommandFrame, DepthImage, GroundTruth, InputFrame, SensorFrame};
use edan_runtime::backend::{Backend, BackendError, CameraInfo};
use edan_runtime::config::{EdanConfig, default_config_path};
use edan_runtime::controller::Controller;
use edan_runtime::executor::Executor;
use edan_runtime::messages::*;
use edan_runtime::record::{Format, RecordSummary, Recorder, RunInfo, Sink};
use edan_sim::scene::Scene;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// One scripted step: at time `at`, any of the fields that are given.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Step {
    /// Time, s.
    pub at: f64,
    /// Request a mode (`hold`, `manual-arm`, `manual-base`, `whole-body`, `following`).
    pub mode: Option<String>,
    /// The 3D input's axes from now on, normalized.
    pub axes: Option<[f64; 3]>,
    /// Press the head switch (the contact closes for 100 ms).
    pub press: Option<bool>,
    /// Another request: `estop`, `reset`, `grasp`, `release`, `task-<name>` (a configured task), `task-cancel`.
    pub event: Option<String>,
}

/// The user reacting to what the task shows: while the running task is in `state`, the 3D
/// input's axes are `axes` (a person following the task's prompts).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct React {
    /// Task state name.
    pub state: String,
    /// Axes while in it, normalized.
    pub axes: [f64; 3],
}

/// The user's 3D input as a sinusoid from `from` to `to`: `offset + amplitude · sin(2π (t − from) / period)`.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Sine {
    /// Start, s.
    pub from: f64,
    /// End, s.
    pub to: f64,
    /// Axes offset, normalized.
    pub offset: [f64; 3],
    /// Axes amplitude, normalized.
    pub amplitude: [f64; 3],
    /// Period, s.
    pub period: f64,
}

/// A push on the hand, in the chair frame C, N.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Push {
    /// Start, s.
    pub from: f64,
    /// End, s.
    pub to: f64,
    /// Force in C's axes, N.
    pub force: [f64; 3],
}

/// An expectation on a metric.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Expect {
    /// Metric name (see `edan report`).
    pub metric: String,
    /// Smallest allowed value.
    pub min: Option<f64>,
    /// Largest allowed value.
    pub max: Option<f64>,
}

/// A scenario file.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Name.
    pub name: String,
    /// What it shows.
    #[serde(default)]
    pub description: String,
    /// Scene file, relative to the scenario.
    pub scene: String,
    /// Configuration file, relative to the scenario (default: the packaged `assets/edan.toml`).
    pub config: Option<String>,
    /// Simulated duration, s.
    pub duration: f64,
    /// Seed (overrides the scene's; `--seed` overrides this).
    pub seed: Option<u64>,
    /// The scripted user.
    #[serde(default)]
    pub script: Vec<Step>,
    /// The user's reactions to task states.
    #[serde(default)]
    pub react: Vec<React>,
    /// Pushes on the hand.
    #[serde(default)]
    pub push: Vec<Push>,
    /// Expectations.
    #[serde(default)]
    pub expect: Vec<Expect>,
    /// Injected hardware faults (simulation).
    #[serde(default)]
    pub fault: Vec<edan_sim::faults::FaultSpec>,
    /// Sinusoidal 3D input.
    #[serde(default)]
    pub sine: Vec<Sine>,
    /// Velocity tracking metrics are measured from this time on, s (after a warm-up).
    #[serde(default)]
    pub measure_from: f64,
    /// `[control.*]` values replacing the configuration's for this scenario (same tables and
    /// keys as the configuration file; checked the same way).
    pub control: Option<toml::Table>,
}

/// A loaded scenario: the file, its scene and configuration, all validated.
#[derive(Clone, Debug)]
pub struct LoadedScenario {
    /// The scenario.
    pub scenario: Scenario,
    /// Its text.
    pub text: String,
    /// Path.
    pub path: PathBuf,
    /// The scene.
    pub scene: Scene,
    /// The scene's text.
    pub scene_text: String,
    /// The scene's path.
    pub scene_path: PathBuf,
    /// The configuration.
    pub config: EdanConfig,
    /// Events of the script, resolved to ticks: (tick, event).
    events: Vec<(u64, Event)>,
    /// Reactions: (task state name, axes).
    reactions: Vec<(String, [f64; 3])>,
}

fn event_named(name: &str) -> Option<Event> {
    Some(match name {
        "estop" => Event::new(EventKind::Estop, 0),
        "reset" => Event::new(EventKind::Reset, 0),
        "grasp" => Event::new(EventKind::Grasp, 1),
        "release" => Event::new(EventKind::Grasp, 0),
        "task-cancel" => Event::new(EventKind::TaskCancel, 0),
        _ => return None,
    })
}

impl LoadedScenario {
    /// Read and check a scenario, its scene and configuration; errors name the file and key.
    pub fn load(path: impl AsRef<Path>) -> Result<LoadedScenario> {
        let path = path.as_ref();
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| bad(&p, format!("{e}")))?;
        Self::parse(&text, path)
    }

    /// Another script (`text`, a scenario whose `scene` is ignored) on `base`'s world and
    /// robot as loaded (its scene, with any variation or plant applied, and its configuration,
    /// with any override or calibration): the calibration's drives.
    pub fn with_script(base: &LoadedScenario, text: &str) -> Result<LoadedScenario> {
        let mut t: toml::Table = toml::from_str(text).map_err(|e| bad("a generated script", format!("{e}")))?;
        let scene = std::path::absolute(&base.scene_path).unwrap_or_else(|_| base.scene_path.clone());
        t.insert("scene".into(), toml::Value::String(scene.display().to_string()));
        t.remove("config");
        let text = toml::to_string(&t).map_err(|e| bad("a generated script", format!("{e}")))?;
        let mut sc = LoadedScenario::parse(&text, &base.path)?;
        sc.scene = base.scene.clone();
        sc.scene_text = base.scene_text.clone();
        sc.config = base.config.clone();
        Ok(sc)
    }

    /// Parse scenario text as if read from `path` (relative paths resolve against it).
    pub fn parse(text: &str, path: &Path) -> Result<LoadedScenario> {
        let p = path.display().to_string();
        let sc: Scenario = toml::from_str(text).map_err(|e| bad(&p, format!("{e}")))?;
        let dir = path.parent().unwrap_or(Path::new("."));
        if !(sc.duration.is_finite() && sc.duration > 0.0 && sc.duration <= 3600.0) {
            return Err(bad(&p, format!("duration = {}: expected a time in (0, 3600] s", sc.duration)));
        }
        let config = match &sc.config {
            Some(c) => EdanConfig::load(dir.join(c)),
            None => default_config_path().and_then(EdanConfig::load),
        }?;
        let config = match &sc.control {
            Some(over) => config.with_control(over, &format!("{p}: [control]"))?,
            None => config,
        };
        let scene_path = dir.join(&sc.scene);
        let scene_text = std::fs::read_to_string(&scene_path).map_err(|e| bad(&p, format!("scene = {:?}: {e}", sc.scene)))?;
        let scene = Scene::load(&scene_path)?;
        if (scene.sim.dt * 1e9).round() as u64 != config.daemon.period_ns {
            return Err(bad(
                &p,
                format!(
                    "the scene's sim.dt ({} s) differs from the configuration's daemon.period_ns ({} ns)",
                    scene.sim.dt, config.daemon.period_ns
                ),
            ));
        }
        let dt = config.dt();
        let mut events = Vec::new();
        for (i, s) in sc.script.iter().enumerate() {
            let key = |k: &str| format!("script[{i}].{k}");
            if !(s.at.is_finite() && s.at >= 0.0 && s.at <= sc.duration) {
                return Err(bad(&p, format!("{} = {}: expected a time in [0, duration]", key("at"), s.at)));
            }
            if i > 0 && s.at < sc.script[i - 1].at {
                return Err(bad(&p, format!("{} = {}: steps must be in time order", key("at"), s.at)));
            }
            let tick = (s.at / dt).round() as u64;
            if let Some(m) = &s.mode {
                let mode = Mode::from_name(m).ok_or_else(|| {
                    let names: Vec<&str> = Mode::ALL.iter().map(|(_, n)| *n).collect();
                    bad(&p, format!("{} = {m:?}: expected one of {}", key("mode"), names.join(", ")))
                })?;
                events.push((tick, Event::new(EventKind::SetMode, mode as u8)));
            }
            if let Some(a) = &s.axes {
                if !a.iter().all(|x| x.is_finite() && x.abs() <= 1.0) {
                    return Err(bad(&p, format!("{} = {a:?}: expected three normalized values in [-1, 1]", key("axes"))));
                }
            }
            if let Some(e) = &s.event {
                let task = e.strip_prefix("task-").and_then(|n| config.task_specs.iter().position(|t| t.name == n));
                let ev = match task {
                    Some(i) if e != "task-cancel" => Event::new(EventKind::TaskStart, i as u8 + 1),
                    _ => event_named(e).ok_or_else(|| {
                        let names: Vec<String> = config.task_specs.iter().map(|t| format!("task-{}", t.name)).collect();
                        bad(
                            &p,
                            format!(
                                "{} = {e:?}: expected estop, reset, grasp, release, task-cancel or one of {}",
                                key("event"),
                                names.join(", ")
                            ),
                        )
                    })?,
                };
                events.push((tick, ev));
            }
        }
        let mut reactions = Vec::new();
        for (i, r) in sc.react.iter().enumerate() {
            if !r.axes.iter().all(|x| x.is_finite() && x.abs() <= 1.0) {
                return Err(bad(&p, format!("react[{i}].axes = {:?}: expected three normalized values in [-1, 1]", r.axes)));
            }
            if !config.task_specs.iter().any(|spec| spec.state_index(&r.state).is_some()) {
                return Err(bad(&p, format!("react[{i}].state = {:?}: no configured task has such a state", r.state)));
            }
            reactions.push((r.state.clone(), r.axes));
        }
        for (i, pu) in sc.push.iter().enumerate() {
            if !(pu.from.is_finite() && pu.to.is_finite() && pu.from < pu.to && pu.force.iter().all(|f| f.is_finite() && f.abs() <= 500.0))
            {
                return Err(bad(&p, format!("push[{i}]: expected from < to and forces within ±500 N")));
            }
        }
        for (i, w) in sc.sine.iter().enumerate() {
            let ok = [w.from, w.to, w.period].iter().all(|x| x.is_finite())
                && w.from >= 0.0
                && w.from < w.to
                && w.period > 0.0
                && (0..3).all(|k| w.offset[k].is_finite() && w.amplitude[k].is_finite() && w.offset[k].abs() + w.amplitude[k].abs() <= 1.0);
            if !ok {
                return Err(bad(&p, format!("sine[{i}]: expected from < to, period > 0 and |offset| + |amplitude| ≤ 1 on every axis")));
            }
        }
        if !(sc.measure_from.is_finite() && sc.measure_from >= 0.0 && sc.measure_from < sc.duration) {
            return Err(bad(&p, format!("measure_from = {}: expected a time in [0, duration)", sc.measure_from)));
        }
        for (i, f) in sc.fault.iter().enumerate() {
            f.validate().map_err(|e| bad(&p, format!("fault[{i}].{e}")))?;
            if f.at > sc.duration {
                return Err(bad(&p, format!("fault[{i}].at = {}: after the scenario's end ({} s)", f.at, sc.duration)));
            }
        }
        for (i, e) in sc.expect.iter().enumerate() {
            if !Metrics::NAMES.contains(&e.metric.as_str()) {
                return Err(bad(&p, format!("expect[{i}].metric = {:?}: unknown; known metrics: {}", e.metric, Metrics::NAMES.join(", "))));
            }
            if e.min.is_none() && e.max.is_none() {
                return Err(bad(&p, format!("expect[{i}]: give min, max or both")));
            }
        }
        Ok(LoadedScenario {
            scenario: sc,
            text: text.to_string(),
            path: path.to_path_buf(),
            scene,
            scene_text,
            scene_path,
            config,
            events,
            reactions,
        })
    }

    /// The seed used: `seed` if given, else the scenario's, else the scene's.
    pub fn seed(&self, seed: Option<u64>) -> u64 {
        seed.or(self.scenario.seed).unwrap_or(self.scene.sim.seed)
    }

    /// The simulated EDAN of this scenario with `seed`: its scene, its injected faults.
    pub fn sim_backend(&self, seed: u64) -> Result<SimBackend> {
        let mut be = SimBackend::new(self.scene.clone(), seed)?;
        be.robot.faults = edan_sim::faults::Faults::new(&self.scenario.fault, self.config.dt())?;
        Ok(be)
    }

    /// The controller of this scenario's configuration, on the configuration's URDF
    /// (`hardware.urdf`; the scene's robot is the simulator's own).
    pub fn controller(&self) -> Result<Controller> {
        let (urdf, _) = self.config.read_urdf()?;
        Ok(Controller::from_config(&self.config, &urdf, &self.config.urdf_name())?)
    }

    /// What a recording of this scenario says about itself, with `seed` and the backend.
    pub fn run_info(&self, seed: u64, backend: &str) -> Result<RunInfo> {
        let (urdf, path) = self.config.read_urdf()?;
        Ok(RunInfo {
            clock: "lockstep".into(),
            config_toml: self.config.text.clone(),
            urdf,
            urdf_path: path.display().to_string(),
            scene_toml: self.scene_text.clone(),
            scene_path: self.scene_path.display().to_string(),
            scenario_toml: self.text.clone(),
            seed,
            backend: backend.into(),
            tasks_toml: self.config.task_texts.clone(),
        })
    }
}

fn bad(path: &str, what: String) -> Error {
    Error::Scenario { path: path.into(), what }
}

/// One expectation's verdict.
#[derive(Clone, Debug, PartialEq)]
pub struct Check {
    /// Metric.
    pub metric: String,
    /// Measured.
    pub value: f64,
    /// Bounds.
    pub min: Option<f64>,
    /// Bounds.
    pub max: Option<f64>,
    /// Held.
    pub passed: bool,
}

/// The outcome of a run.
#[derive(Clone, Debug)]
pub struct RunOutcome {
    /// Scenario name.
    pub name: String,
    /// Seed used.
    pub seed: u64,
    /// Ticks run.
    pub ticks: u64,
    /// Metrics.
    pub metrics: BTreeMap<String, f64>,
    /// Expectations.
    pub checks: Vec<Check>,
    /// All expectations held.
    pub passed: bool,
    /// The recording, if any.
    pub record: Option<RecordSummary>,
    /// Wall-clock duration of the run, s.
    pub wall_secs: f64,
    /// The task states the run went through: (time entered, s; task; state).
    pub phases: Vec<(f64, String, String)>,
    /// Door detections that failed, and the last reason.
    pub perception_failures: (u64, String),
}

/// Where a scenario's simulator runs.
#[derive(Clone, Debug, Default)]
pub enum SimLocation {
    /// In this process.
    #[default]
    InProcess,
    /// In its own process (`<exe> sim serve`) on namespace `ns`.
    Process {
        /// The `edan` executable.
        exe: PathBuf,
        /// Namespace.
        ns: String,
    },
}

/// The simulated robot of a scenario run, wherever it runs.
pub enum SimHost {
    /// In this process (the scripted user's hands on its devices).
    InProcess(SimBackend),
    /// In its own process (which runs the scripted user itself).
    Process(SimProcessBackend),
}

impl SimHost {
    /// The in-process simulator, for the scripted user's hands on its devices.
    pub fn sim(&mut self) -> Option<&mut SimBackend> {
        match self {
            SimHost::InProcess(b) => Some(b),
            SimHost::Process(_) => None,
        }
    }

    /// The world's ground truth (for the recording and the metrics).
    pub fn ground_truth(&self) -> Option<GroundTruth> {
        match self {
            SimHost::InProcess(b) => b.ground_truth(),
            SimHost::Process(b) => b.ground_truth(),
        }
    }
}

impl Backend for SimHost {
    fn read(&mut self, s: &mut SensorFrame, i: &mut InputFrame) -> std::result::Result<(), BackendError> {
        match self {
            SimHost::InProcess(b) => b.read(s, i),
            SimHost::Process(b) => b.read(s, i),
        }
    }
    fn write(&mut self, c: &CommandFrame) -> std::result::Result<(), BackendError> {
        match self {
            SimHost::InProcess(b) => b.write(c),
            SimHost::Process(b) => b.write(c),
        }
    }
    fn step(&mut self) {
        match self {
            SimHost::InProcess(b) => b.step(),
            SimHost::Process(b) => b.step(),
        }
    }
    fn camera(&self) -> Option<CameraInfo> {
        match self {
            SimHost::InProcess(b) => b.camera(),
            SimHost::Process(b) => b.camera(),
        }
    }
    fn depth_ready(&self) -> bool {
        match self {
            SimHost::InProcess(b) => b.depth_ready(),
            SimHost::Process(b) => b.depth_ready(),
        }
    }
    fn read_depth(&mut self, out: &mut DepthImage) -> std::result::Result<bool, BackendError> {
        match self {
            SimHost::InProcess(b) => b.read_depth(out),
            SimHost::Process(b) => b.read_depth(out),
        }
    }
    fn publishes_frames(&self) -> bool {
        matches!(self, SimHost::Process(_))
    }
}

/// Run `sc` with `seed`, recording to `record` if given; `progress` is called with the
/// fraction done about a hundred times.
pub fn run(sc: &LoadedScenario, seed: Option<u64>, record: Option<&Path>, progress: &mut dyn FnMut(f64)) -> Result<RunOutcome> {
    run_with(sc, seed, record, &SimLocation::InProcess, progress)
}

/// Where a run's messages go and how fast it runs.
#[derive(Default)]
pub struct RunOutput {
    /// The recording's file, if any.
    pub record: Option<PathBuf>,
    /// How the recording (and the live view) encode their channels.
    pub format: Format,
    /// The live view, if any: the recording's channels while the run goes.
    pub live: Option<edan_runtime::live::Live>,
    /// Pace relative to real time (0: as fast as possible; 1 for someone watching live).
    pub pace: f64,
}

impl RunOutput {
    /// Record to `path` (if given) in the default format, as fast as possible.
    pub fn file(path: Option<&Path>) -> RunOutput {
        RunOutput { record: path.map(Path::to_path_buf), ..Default::default() }
    }
}

/// [`run`] with the simulator in process or in its own process.
pub fn run_with(
    sc: &LoadedScenario,
    seed: Option<u64>,
    record: Option<&Path>,
    at: &SimLocation,
    progress: &mut dyn FnMut(f64),
) -> Result<RunOutcome> {
    run_observed(sc, seed, RunOutput::file(record), at, progress, &mut |_, _| {})
}

/// [`run_with`] writing and serving to `out`, calling `observe(tick, executor)` after every
/// tick (the soak's probes).
pub fn run_observed(
    sc: &LoadedScenario,
    seed: Option<u64>,
    out: RunOutput,
    at: &SimLocation,
    progress: &mut dyn FnMut(f64),
    observe: &mut dyn FnMut(u64, &Executor<SimHost>),
) -> Result<RunOutcome> {
    let t0 = std::time::Instant::now();
    let seed = sc.seed(seed);
    let cfg = &sc.config;
    let ctl = sc.controller()?;
    let info = sc.run_info(
        seed,
        match at {
            SimLocation::InProcess => "sim",
            SimLocation::Process { .. } => "sim-process",
        },
    )?;
    let backend = match at {
        SimLocation::InProcess => SimHost::InProcess(sc.sim_backend(seed)?),
        SimLocation::Process { exe, ns } => SimHost::Process(SimProcessBackend::spawn(exe, ns, &sc.scene_path, seed, Some(&sc.path))?),
    };
    let RunOutput { record, format, live, pace } = out;
    let sink = Sink { path: record, live, format };
    let rec = if sink.is_some() {
        Some(Recorder::start_with(
            sink,
            &info,
            cfg.daemon.record_queue,
            true,
            cfg.daemon.viz_rate_hz,
            Some(Box::new(crate::world_view::SceneView::new(&sc.scene))),
        )?)
    } else {
        None
    };
    let mut ex = Executor::new(ctl, backend, rec);
    ex.truth = Some(SimHost::ground_truth);
    let dt = cfg.dt();
    let n = (sc.scenario.duration / dt).round() as u64;
    let mut metrics = Metrics::new();
    metrics.injected_at = edan_sim::faults::Faults::new(&sc.scenario.fault, dt)?.first_tick();
    metrics.tracking_from = (sc.scenario.measure_from / dt).round() as u64;
    metrics.contact_bound = if cfg.control.contact.enabled { cfg.control.contact.force } else { f64::INFINITY };
    let mut next_event = 0;
    let mut step_i = 0;
    let mut user = ScriptedUser::default();
    let mut phases = Vec::new();
    let mut last_phase = (0u8, 0u8);
    let pace_period = if pace > 0.0 && pace.is_finite() { Some(dt / pace) } else { None };
    for k in 0..n {
        if let Some(p) = pace_period {
            // Paced for a watcher: tick k no earlier than k periods after the start.
            let due = t0 + std::time::Duration::from_secs_f64(k as f64 * p);
            let now = std::time::Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
        // The scripted user acts on the devices at this tick.
        user.act(&sc.scenario, k, dt, &mut step_i, ex.backend.sim());
        user.react(&sc.reactions, ex.ctl.task(), ex.backend.sim());
        let mut events = EventFrame::default();
        while next_event < sc.events.len() && sc.events[next_event].0 <= k {
            let e = sc.events[next_event].1;
            // As the daemon does: only accepted events enter the tick.
            if ex.ctl.validate(&e).is_ok() {
                events.push(e);
            }
            next_event += 1;
        }
        ex.tick(&mut events, None);
        observe(k, &ex);
        metrics.update(&ex.ctl.state, ex.last.truth.as_ref(), dt);
        let st = &ex.ctl.state;
        if (st.task, st.task_state) != last_phase {
            last_phase = (st.task, st.task_state);
            if let Some(t) = ex.ctl.task() {
                phases.push((k as f64 * dt, t.spec.name.clone(), t.state_name().to_string()));
            }
        }
        if k % (n / 100).max(1) == 0 {
            progress(k as f64 / n as f64);
        }
    }
    progress(1.0);
    let record = match ex.recorder.take() {
        Some(r) => Some(r.finish()?),
        None => None,
    };
    if ex.backend_errors.0 > 0 {
        return Err(Error::Backend { count: ex.backend_errors.0, last: ex.backend_errors.1.clone() });
    }
    let metrics = metrics.finish();
    let mut checks = Vec::new();
    for e in &sc.scenario.expect {
        let value = metrics.get(&e.metric).copied().unwrap_or(f64::NAN);
        let passed = value.is_finite() && e.min.is_none_or(|m| value >= m) && e.max.is_none_or(|m| value <= m);
        checks.push(Check { metric: e.metric.clone(), value, min: e.min, max: e.max, passed });
    }
    Ok(RunOutcome {
        name: sc.scenario.name.clone(),
        seed,
        ticks: n,
        passed: checks.iter().all(|c| c.passed),
        metrics,
        checks,
        record,
        wall_secs: t0.elapsed().as_secs_f64(),
        phases,
        perception_failures: ex.perception.failures.clone(),
    })
}

/// The scripted user's hands on the simulated devices: the 3D input's axes, the head
/// switch contact, pushes on the hand.
#[derive(Default)]
pub struct ScriptedUser {
    axes: [f64; 3],
    press_until: u64,
}

impl ScriptedUser {
    /// Apply the script's device actions due at tick `k` to the simulator `sim` (none when
    /// the simulator runs in its own process, whose own scripted user acts there).
    pub fn act(&mut self, sc: &Scenario, k: u64, dt: f64, step_i: &mut usize, sim: Option<&mut SimBackend>) {
        while *step_i < sc.script.len() && (sc.script[*step_i].at / dt).round() as u64 <= k {
            let s = &sc.script[*step_i];
            if let Some(a) = s.axes {
                self.axes = a;
            }
            if s.press == Some(true) {
                self.press_until = k + (0.1 / dt).round() as u64;
            }
            *step_i += 1;
        }
        let Some(be) = sim else { return };
        let t = k as f64 * dt;
        let mut axes = self.axes;
        for w in &sc.sine {
            if t >= w.from && t < w.to {
                let s = (std::f64::consts::TAU * (t - w.from) / w.period).sin();
                axes = [w.offset[0] + w.amplitude[0] * s, w.offset[1] + w.amplitude[1] * s, w.offset[2] + w.amplitude[2] * s];
            }
        }
        be.robot.set_input(axes);
        be.robot.set_head_switch(k < self.press_until);
        let theta = be.robot.sim.robot.root_state().0[2]; // the chair's true heading (a push fixed in the chair)
        be.hand_force = [0.0; 3];
        for pu in &sc.push {
            if t >= pu.from && t < pu.to {
                let (s, c) = theta.sin_cos();
                be.hand_force = [c * pu.force[0] - s * pu.force[1], s * pu.force[0] + c * pu.force[1], pu.force[2]];
            }
        }
    }

    /// While the running task is in a state the scenario reacts to, the 3D input follows the
    /// reaction (applied after [`Self::act`]).
    pub fn react(&mut self, reactions: &[(String, [f64; 3])], task: Option<&edan_control::TaskRun>, sim: Option<&mut SimBackend>) {
        let Some(task) = task.filter(|t| t.outcome.is_none()) else {
            return;
        };
        if let Some((_, axes)) = reactions.iter().find(|(name, _)| name == task.state_name()) {
            if let Some(be) = sim {
                be.robot.set_input(*axes);
            }
        }
    }
}
