//! `assets/edan.toml`: the daemon's settings and the control laws' gains in one file,
//! validated at start-up; every error names the file and the key.

use edan_control::{ControlConfig, TaskSpec};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// Wall-clock mode settings.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RealtimeConfig {
    /// SCHED_FIFO priority (1–99).
    pub priority: i32,
    /// mlockall the process.
    pub lock_memory: bool,
    /// Consecutive deadline misses before the safe state.
    pub overrun_limit: u64,
}

/// The `[daemon]` table.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaemonConfig {
    /// Control period, ns.
    pub period_ns: u64,
    /// iceoryx2 service prefix (`edan/<namespace>/...`).
    pub namespace: String,
    /// Teleop deadman, ms.
    pub deadman_ms: u64,
    /// Head-switch debounce, ticks.
    pub head_switch_debounce_ticks: u32,
    /// Ticks buffered between the control thread and the recorder.
    pub record_queue: usize,
    /// Rate of the Foxglove 3D topics in recordings, Hz.
    pub viz_rate_hz: f64,
    /// Rate at which the daemon records depth images (every image goes over iceoryx2), Hz.
    pub depth_record_hz: f64,
    /// Shared-control task files, relative to the config file; `edan task <name>` starts one.
    #[serde(default)]
    pub tasks: Vec<String>,
    /// A group whose members may command the robot besides the daemon's user (the key file
    /// is made readable to it); absent: the daemon's user only.
    #[serde(default)]
    pub access_group: Option<String>,
    /// Wall-clock mode.
    pub realtime: RealtimeConfig,
}

/// The `[hardware]` table: what the controller knows of the robot beyond the URDF (which
/// gives the wheel radius, the track, the arm's kinematics and dynamics): the devices'
/// data-sheet numbers. Never taken from a simulator's scene.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HardwareConfig {
    /// The robot's URDF, relative to the configuration file.
    pub urdf: String,
    /// Wheel encoders.
    pub encoders: edan_hw::EncoderConfig,
    /// The wheelchair's analog port.
    pub analog_port: edan_hw::AnalogPortConfig,
    /// The chair's static input map (its power module's programmed settings).
    pub chair_map: edan_hw::ChairInputMap,
    /// The odometry's calibration of this chair (`edan calibrate odometry`): the tyres'
    /// rolling radii and the track as measured, over the URDF's. Absent: the URDF's.
    #[serde(default)]
    pub odometry: OdometryCalibration,
}

/// `[hardware.odometry]`: what a calibration found of the chair's wheels (UMBmark-style: a
/// straight run and a turn on the spot, each measured on the floor by hand).
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OdometryCalibration {
    /// Effective rolling radius of the right and left drive wheel over the URDF's.
    pub wheel_radius_scale: [f64; 2],
    /// The track (contact to contact) over the URDF's.
    pub track_scale: f64,
}

impl Default for OdometryCalibration {
    fn default() -> Self {
        OdometryCalibration { wheel_radius_scale: [1.0; 2], track_scale: 1.0 }
    }
}

impl OdometryCalibration {
    /// The factors a chair can have: within 10 % of its URDF (a tyre 10 % off its data sheet
    /// is flat or not the chair's; a larger value is a mistake in the measurement).
    pub const PLAUSIBLE: std::ops::RangeInclusive<f64> = 0.9..=1.1;

    /// Whether every factor is finite and in [`Self::PLAUSIBLE`].
    pub fn is_plausible(&self) -> bool {
        self.wheel_radius_scale.iter().chain([&self.track_scale]).all(|x| x.is_finite() && Self::PLAUSIBLE.contains(x))
    }

    /// `[hardware.odometry]` as TOML text.
    pub fn to_toml(&self) -> String {
        format!(
            "[hardware.odometry]\nwheel_radius_scale = [{:.6}, {:.6}]  # right, left: rolling radius over the URDF's\ntrack_scale = {:.6}\n",
            self.wheel_radius_scale[0], self.wheel_radius_scale[1], self.track_scale
        )
    }
}

/// The whole file.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EdanConfig {
    /// Daemon settings.
    pub daemon: DaemonConfig,
    /// The hardware as the controller knows it.
    pub hardware: HardwareConfig,
    /// Control laws.
    pub control: ControlConfig,
    /// Settings of the backends, one table each (`[backend.sim]`, `[backend.loopback]`),
    /// read by whoever builds that backend (the runtime only for its own loopback backend).
    #[serde(default)]
    pub backend: toml::Table,
    /// Directory of the file (for relative paths).
    #[serde(skip)]
    pub dir: PathBuf,
    /// The file (empty for text).
    #[serde(skip)]
    pub path: PathBuf,
    /// The file's text, as read (recorded with every run so replay uses the same gains).
    #[serde(skip)]
    pub text: String,
    /// The tasks of `daemon.tasks`, read and checked (in that order).
    #[serde(skip)]
    pub task_specs: Vec<TaskSpec>,
    /// Their texts (recorded with every run).
    #[serde(skip)]
    pub task_texts: Vec<String>,
}

/// A configuration error: file, and what is wrong where.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// The packaged assets (the default configuration) could not be found.
    #[error(transparent)]
    Assets(#[from] edan_model::assets::AssetError),
    /// The TOML is malformed, a key is unknown or missing, or a type is wrong.
    #[error("{path}: {what}")]
    Parse {
        /// File.
        path: String,
        /// toml's message (names the key and line).
        what: String,
    },
    /// A value is out of range.
    #[error("{path}: {what}")]
    Invalid {
        /// File.
        path: String,
        /// Key, value and expectation.
        what: String,
    },
}

/// Read a task file, with the base it `extends` resolved into it (a derived task is
/// recorded resolved, so replay needs no other file). The error names the file and key.
pub fn read_task(path: &Path) -> Result<String, ConfigError> {
    let origin = path.display().to_string();
    let invalid = |e: edan_control::Error| ConfigError::Invalid { path: origin.clone(), what: e.to_string() };
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { path: origin.clone(), source })?;
    let Some(base) = edan_control::task::extends_of(&text, &origin).map_err(invalid)? else {
        return Ok(text);
    };
    let bp = path.parent().unwrap_or(Path::new(".")).join(&base);
    let base_origin = bp.display().to_string();
    let base_text = std::fs::read_to_string(&bp)
        .map_err(|e| ConfigError::Invalid { path: origin.clone(), what: format!("extends = {base:?}: {base_origin}: {e}") })?;
    edan_control::task::resolve_extends(&text, &origin, &base_text, &base_origin).map_err(invalid)
}

/// Read and check a task file (resolving `extends`); errors name the file and the key.
pub fn load_task(path: impl AsRef<Path>) -> Result<TaskSpec, ConfigError> {
    let path = path.as_ref();
    let p = path.display().to_string();
    let text = read_task(path)?;
    TaskSpec::parse(&text, &p).map_err(|e| ConfigError::Invalid { path: p, what: e.to_string() })
}

/// The packaged default configuration file (`edan.toml` of the packaged assets,
/// `edan_model::assets`).
pub fn default_config_path() -> Result<PathBuf, ConfigError> {
    edan_model::assets::path("edan.toml").map_err(ConfigError::from)
}

/// Valid namespace: 1–32 of `[A-Za-z0-9_-]` (it becomes part of service and file names).
pub fn valid_namespace(ns: &str) -> bool {
    !ns.is_empty() && ns.len() <= 32 && ns.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'-')
}

impl EdanConfig {
    /// Read and validate a file.
    pub fn load(path: impl AsRef<Path>) -> Result<EdanConfig, ConfigError> {
        let path = path.as_ref();
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io { path: p.clone(), source })?;
        let mut c = Self::parse(&text, &p)?;
        c.dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        c.path = path.to_path_buf();
        let mut texts = Vec::new();
        for (i, t) in c.daemon.tasks.iter().enumerate() {
            let text = read_task(&c.dir.join(t))
                .map_err(|e| ConfigError::Invalid { path: p.clone(), what: format!("daemon.tasks[{i}] = {t:?}: {e}") })?;
            texts.push(text);
        }
        c.set_tasks(texts, &p)?;
        Ok(c)
    }

    /// This configuration with the `[control.*]` values of `over` replacing its own (a
    /// scenario's `[control]` table), checked like the file; the text it records is the merged one.
    pub fn with_control(&self, over: &toml::Table, name: &str) -> Result<EdanConfig, ConfigError> {
        self.with_table("control", over, name)
    }

    /// This configuration with `[hardware.odometry]` set to `cal` (the text too, so that a
    /// recording carries what the controller ran with).
    pub fn with_odometry_calibration(&self, cal: &OdometryCalibration, name: &str) -> Result<EdanConfig, ConfigError> {
        let t: toml::Table = toml::from_str(&cal.to_toml()).map_err(|e| ConfigError::Parse { path: name.into(), what: e.to_string() })?;
        match t.get("hardware") {
            Some(toml::Value::Table(h)) => self.with_table("hardware", h, name),
            _ => unreachable!("to_toml writes [hardware.odometry]"),
        }
    }

    /// The same configuration with the chair's input map `m` in `[hardware.chair_map]` (the
    /// output of `edan calibrate chair`); `name` names the result in errors.
    pub fn with_chair_map(&self, m: &edan_hw::ChairInputMap, name: &str) -> Result<EdanConfig, ConfigError> {
        let t: toml::Table =
            toml::from_str(&chair_map_toml(m)).map_err(|e| ConfigError::Parse { path: name.into(), what: e.to_string() })?;
        match t.get("hardware") {
            Some(toml::Value::Table(h)) => self.with_table("hardware", h, name),
            _ => unreachable!("chair_map_toml writes [hardware.chair_map]"),
        }
    }

    fn with_table(&self, key: &str, over: &toml::Table, name: &str) -> Result<EdanConfig, ConfigError> {
        fn merge(into: &mut toml::Table, from: &toml::Table) {
            for (k, v) in from {
                match (into.get_mut(k), v) {
                    (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
                    _ => {
                        into.insert(k.clone(), v.clone());
                    }
                }
            }
        }
        let mut t: toml::Table = toml::from_str(&self.text).map_err(|e| ConfigError::Parse { path: name.into(), what: e.to_string() })?;
        match t.get_mut(key) {
            Some(toml::Value::Table(c)) => merge(c, over),
            _ => return Err(ConfigError::Invalid { path: name.into(), what: format!("the configuration has no [{key}] table") }),
        }
        let text = toml::to_string(&t).map_err(|e| ConfigError::Parse { path: name.into(), what: e.to_string() })?;
        let mut c = Self::parse(&text, name)?;
        c.dir = self.dir.clone();
        c.path = self.path.clone();
        c.set_tasks(self.task_texts.clone(), name)?;
        Ok(c)
    }

    /// Parse the task files' `texts` (in `daemon.tasks` order); `name` is used in errors.
    pub fn set_tasks(&mut self, texts: Vec<String>, name: &str) -> Result<(), ConfigError> {
        self.set_tasks_checked(texts, name, true)
    }

    /// [`Self::set_tasks`] for the tasks a recording ran with: they replay as they ran, even
    /// where today's rules refuse them (`TaskSpec::parse_recorded`).
    pub fn set_recorded_tasks(&mut self, texts: Vec<String>, name: &str) -> Result<(), ConfigError> {
        self.set_tasks_checked(texts, name, false)
    }

    fn set_tasks_checked(&mut self, texts: Vec<String>, name: &str, today: bool) -> Result<(), ConfigError> {
        let mut specs = Vec::new();
        for (i, text) in texts.iter().enumerate() {
            let origin = self.daemon.tasks.get(i).cloned().unwrap_or_else(|| format!("task {i}"));
            let spec = if today { TaskSpec::parse(text, &origin) } else { TaskSpec::parse_recorded(text, &origin) }
                .map_err(|e| ConfigError::Invalid { path: name.into(), what: format!("daemon.tasks[{i}]: {e}") })?;
            if specs.iter().any(|s: &TaskSpec| s.name == spec.name) {
                return Err(ConfigError::Invalid {
                    path: name.into(),
                    what: format!("daemon.tasks[{i}]: a second task named {:?}", spec.name),
                });
            }
            specs.push(spec);
        }
        if specs.len() > 250 {
            return Err(ConfigError::Invalid { path: name.into(), what: "daemon.tasks: at most 250 tasks".into() });
        }
        self.task_specs = specs;
        self.task_texts = texts;
        Ok(())
    }

    /// Parse and validate text; `name` is used in errors.
    pub fn parse(text: &str, name: &str) -> Result<EdanConfig, ConfigError> {
        let mut c: EdanConfig = toml::from_str(text).map_err(|e| {
            let what = e.to_string();
            let moved = what.contains("unknown field `scene`");
            ConfigError::Parse {
                path: name.into(),
                what: if moved {
                    format!("{what}\ndaemon.scene moved to [backend.sim] scene (the simulator's setting, not the daemon's)")
                } else {
                    what
                },
            }
        })?;
        c.text = text.to_string();
        let bad = |what: String| Err(ConfigError::Invalid { path: name.into(), what });
        let h = &c.hardware;
        if h.urdf.is_empty() {
            return bad("hardware.urdf = \"\": expected the robot's URDF file".into());
        }
        h.analog_port.validate().map_err(|e| ConfigError::Invalid { path: name.into(), what: format!("hardware.analog_port: {e}") })?;
        h.chair_map.validate().map_err(|e| ConfigError::Invalid { path: name.into(), what: format!("hardware.chair_map: {e}") })?;
        let o = &h.odometry;
        if !o.is_plausible() {
            let (lo, hi) = (OdometryCalibration::PLAUSIBLE.start(), OdometryCalibration::PLAUSIBLE.end());
            return bad(format!(
                "hardware.odometry = {o:?}: expected each wheel_radius_scale and the track_scale in [{lo}, {hi}] (a chair within 10 % of its URDF)"
            ));
        }
        if h.encoders.counts_per_rev == 0 || h.encoders.sign.iter().any(|s| *s != 1 && *s != -1) {
            return bad(format!("hardware.encoders = {:?}: expected counts_per_rev > 0 and each sign +1 or -1", h.encoders));
        }
        c.control.validate().map_err(|e| ConfigError::Invalid { path: name.into(), what: e.to_string() })?;
        let d = &c.daemon;
        if !(100_000..=100_000_000).contains(&d.period_ns) {
            return bad(format!("daemon.period_ns = {}: expected a period in 100000..=100000000 ns", d.period_ns));
        }
        if !valid_namespace(&d.namespace) {
            return bad(format!("daemon.namespace = {:?}: expected 1-32 characters of A-Z a-z 0-9 _ -", d.namespace));
        }
        if !(1..=10_000).contains(&d.deadman_ms) {
            return bad(format!("daemon.deadman_ms = {}: expected 1..=10000 ms", d.deadman_ms));
        }
        if !(1..=1000).contains(&d.head_switch_debounce_ticks) {
            return bad(format!("daemon.head_switch_debounce_ticks = {}: expected 1..=1000", d.head_switch_debounce_ticks));
        }
        if !(16..=10_000_000).contains(&d.record_queue) {
            return bad(format!("daemon.record_queue = {}: expected 16..=10000000 ticks", d.record_queue));
        }
        if !(d.viz_rate_hz.is_finite() && d.viz_rate_hz > 0.0 && d.viz_rate_hz <= 100.0) {
            return bad(format!("daemon.viz_rate_hz = {}: expected a rate in (0, 100] Hz", d.viz_rate_hz));
        }
        if !(d.depth_record_hz.is_finite() && d.depth_record_hz > 0.0 && d.depth_record_hz <= 30.0) {
            return bad(format!("daemon.depth_record_hz = {}: expected a rate in (0, 30] Hz", d.depth_record_hz));
        }
        if !(1..=99).contains(&d.realtime.priority) {
            return bad(format!("daemon.realtime.priority = {}: expected a SCHED_FIFO priority in 1..=99", d.realtime.priority));
        }
        if d.realtime.overrun_limit == 0 {
            return bad("daemon.realtime.overrun_limit = 0: expected at least 1".into());
        }
        Ok(c)
    }

    /// The URDF path, resolved against the file's directory.
    pub fn urdf_path(&self) -> PathBuf {
        self.dir.join(&self.hardware.urdf)
    }

    /// The URDF's text (`hardware.urdf`) and its path; the error names the key and the file.
    /// (Errors of the URDF itself name it as [`Self::urdf_name`] does.)
    pub fn read_urdf(&self) -> Result<(String, PathBuf), ConfigError> {
        let path = self.urdf_path();
        let text = std::fs::read_to_string(&path).map_err(|e| ConfigError::Invalid {
            path: self.name(),
            what: format!("hardware.urdf = {:?}: {}: {e}", self.hardware.urdf, path.display()),
        })?;
        Ok((text, path))
    }

    /// How the URDF is named in errors: its path and the key it came from.
    pub fn urdf_name(&self) -> String {
        format!("{} (hardware.urdf of {})", self.urdf_path().display(), self.name())
    }

    /// The file's name for messages (its path, or "configuration" for text).
    pub fn name(&self) -> String {
        if self.path.as_os_str().is_empty() { "configuration".into() } else { self.path.display().to_string() }
    }

    /// The settings table of backend `name` (`[backend.<name>]`), if the file has one.
    pub fn backend_table(&self, name: &str) -> Option<&toml::Table> {
        self.backend.get(name).and_then(|v| v.as_table())
    }

    /// Control period, s.
    pub fn dt(&self) -> f64 {
        self.daemon.period_ns as f64 * 1e-9
    }
}

/// `[hardware.chair_map]` with the values of `m`, as the configuration file holds it.
pub fn chair_map_toml(m: &edan_hw::ChairInputMap) -> String {
    format!(
        "[hardware.chair_map]\ndeadband = {:.4}\nshaping_exponent = {:.4}\nmax_forward = {:.4}\nmax_reverse = {:.4}\nmax_turn = {:.4}\nturn_at_max_speed = {:.4}\n",
        m.deadband, m.shaping_exponent, m.max_forward, m.max_reverse, m.max_turn, m.turn_at_max_speed
    )
}
