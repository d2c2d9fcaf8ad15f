//! Injected hardware faults: what a broken sensor, actuator or world does to the signals a
//! driver delivers, selectable from a scenario (`[[fault]]`). Each fault acts on the
//! simulated devices only (raw units, as a real failing device would), never on the
//! controller; the controller has to notice it from what it reads.

use serde::Deserialize;

/// What breaks.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// A wheel encoder's count stops changing (`index`: wheel 0 right, 1 left).
    EncoderStuck,
    /// A wheel encoder's count jumps by `value` counts (default 20 000) and stays offset.
    EncoderJump,
    /// A joint torque sensor (`index`) reads `value` N·m (default 400) more.
    TorqueSpike,
    /// A joint torque sensor (`index`) reads NaN.
    TorqueNan,
    /// A drive wheel's (`index`) tyre friction drops to `value` times nominal (default 0.05: ice).
    WheelSlip,
    /// The analog port's output is stuck at the volts it had when the fault began.
    AnalogStuck,
    /// The head switch contact chatters (a random level every tick).
    HeadSwitchBounce,
    /// The camera delivers no images.
    CameraDrop,
    /// The camera delivers garbage: random ranges and NaN pixels.
    CameraGarbage,
    /// The door's hinge jams: its friction becomes `value` N·m (default 500).
    DoorJam,
    /// The hand loses its grasp and cannot close again while the fault lasts.
    GraspLost,
    /// The sensor stream stops: every device keeps delivering its last frame (a hung driver).
    SensorStop,
    /// Each read of the sensors stalls for `value` ms (default 3): a driver or bus that is
    /// late, for the deadline tests of wall-clock mode.
    SlowTick,
}

impl FaultKind {
    /// Every kind with its scenario name.
    pub const ALL: [(FaultKind, &'static str); 13] = [
        (FaultKind::EncoderStuck, "encoder_stuck"),
        (FaultKind::EncoderJump, "encoder_jump"),
        (FaultKind::TorqueSpike, "torque_spike"),
        (FaultKind::TorqueNan, "torque_nan"),
        (FaultKind::WheelSlip, "wheel_slip"),
        (FaultKind::AnalogStuck, "analog_stuck"),
        (FaultKind::HeadSwitchBounce, "head_switch_bounce"),
        (FaultKind::CameraDrop, "camera_drop"),
        (FaultKind::CameraGarbage, "camera_garbage"),
        (FaultKind::DoorJam, "door_jam"),
        (FaultKind::GraspLost, "grasp_lost"),
        (FaultKind::SensorStop, "sensor_stop"),
        (FaultKind::SlowTick, "slow_tick"),
    ];

    /// The scenario name.
    pub fn name(self) -> &'static str {
        FaultKind::ALL.iter().find(|(k, _)| *k == self).map_or("?", |(_, n)| n)
    }

    /// How many devices `index` may select (0: the kind takes no index).
    fn indices(self) -> usize {
        match self {
            FaultKind::EncoderStuck | FaultKind::EncoderJump | FaultKind::WheelSlip => 2,
            FaultKind::TorqueSpike | FaultKind::TorqueNan => 8,
            _ => 0,
        }
    }
}

/// One injected fault: `kind` from time `at` until `until` (s; open-ended when absent).
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// What breaks.
    pub kind: FaultKind,
    /// Start, s.
    pub at: f64,
    /// End, s (absent: to the end of the run).
    pub until: Option<f64>,
    /// Which wheel (0, 1) or joint (0-7), for the kinds that name one.
    #[serde(default)]
    pub index: usize,
    /// The kind's magnitude (see [`FaultKind`]).
    pub value: Option<f64>,
}

impl FaultSpec {
    /// Check the fields; the error names the field.
    pub fn validate(&self) -> crate::Result<()> {
        let bad = |key: &str, what: String| Err(crate::SimError::Fault { path: String::new(), key: key.into(), what });
        if !(self.at.is_finite() && self.at >= 0.0) {
            return bad("at", format!("{}: expected a time ≥ 0 s", self.at));
        }
        if let Some(u) = self.until {
            if !(u.is_finite() && u > self.at) {
                return bad("until", format!("{u}: expected a time after at = {}", self.at));
            }
        }
        let n = self.kind.indices();
        if n == 0 && self.index != 0 {
            return bad("index", format!("{}: {} names no device", self.index, self.kind.name()));
        }
        if n > 0 && self.index >= n {
            return bad("index", format!("{}: {} has devices 0..{}", self.index, self.kind.name(), n - 1));
        }
        if let Some(v) = self.value {
            let ok = match self.kind {
                FaultKind::WheelSlip => v.is_finite() && (0.0..=1.0).contains(&v),
                FaultKind::DoorJam => v.is_finite() && v >= 0.0 && v <= 1e5,
                FaultKind::EncoderJump | FaultKind::TorqueSpike => v.is_finite() && v.abs() <= 1e9,
                FaultKind::SlowTick => v.is_finite() && (0.0..=1000.0).contains(&v),
                _ => false,
            };
            if !ok {
                return bad("value", format!("{v}: out of range for {} (or it takes no value)", self.kind.name()));
            }
        }
        Ok(())
    }

    /// The tick range [start, end) at control period `dt`.
    pub fn ticks(&self, dt: f64) -> (u64, u64) {
        ((self.at / dt).round() as u64, self.until.map_or(u64::MAX, |u| (u / dt).round() as u64))
    }
}

/// A file of faults alone (`edan daemon --faults FILE`): `[[fault]]` tables.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FaultFile {
    /// The faults.
    #[serde(default)]
    pub fault: Vec<FaultSpec>,
}

impl FaultFile {
    /// Read and check a fault file; errors name the file and `fault[i].<field>`.
    pub fn load(path: &std::path::Path, dt: f64) -> crate::Result<Faults> {
        let p = path.display().to_string();
        let file = |what: String| crate::SimError::FaultFile { path: p.clone(), what };
        let text = std::fs::read_to_string(path).map_err(|e| file(e.to_string()))?;
        let f: FaultFile = toml::from_str(&text).map_err(|e| file(e.to_string()))?;
        Faults::new(&f.fault, dt).map_err(|e| match e {
            crate::SimError::Fault { key, what, .. } => crate::SimError::Fault { path: p.clone(), key, what },
            e => e,
        })
    }
}

/// The faults of a run, with the state the active ones keep.
#[derive(Clone, Debug, Default)]
pub struct Faults {
    /// The faults, with their tick ranges.
    pub specs: Vec<(FaultSpec, u64, u64)>,
    /// Encoder counts frozen by `encoder_stuck`.
    pub stuck_counts: [Option<u32>; 2],
    /// Volts frozen by `analog_stuck`.
    pub stuck_volts: Option<[f64; 2]>,
    /// The hinge friction before a jam, to restore after it.
    pub hinge_friction: Option<f64>,
    /// The last frames a stopped sensor stream keeps delivering.
    pub frozen: Option<FrozenFrames>,
}

/// The frames a hung driver repeats.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrozenFrames {
    /// Encoders.
    pub encoders: edan_hw::EncoderFrame,
    /// Arm.
    pub arm: edan_hw::ArmState,
    /// Hand.
    pub hand: edan_hw::HandState,
    /// Head switch.
    pub switch: edan_hw::DigitalInput,
    /// 3D input.
    pub input: edan_hw::InputFrame,
}

impl Faults {
    /// The faults of `specs` at control period `dt` (validated: errors name `fault[i]`).
    pub fn new(specs: &[FaultSpec], dt: f64) -> crate::Result<Faults> {
        let mut out = Faults::default();
        for (i, s) in specs.iter().enumerate() {
            s.validate().map_err(|e| match e {
                crate::SimError::Fault { path, key, what } => crate::SimError::Fault { path, key: format!("fault[{i}].{key}"), what },
                e => e,
            })?;
            let (a, b) = s.ticks(dt);
            out.specs.push((*s, a, b));
        }
        Ok(out)
    }

    /// The first fault of `kind` active at `tick` (on device `index` when the kind names one).
    pub fn active(&self, kind: FaultKind, index: usize, tick: u64) -> Option<&FaultSpec> {
        self.specs
            .iter()
            .find(|(s, a, b)| s.kind == kind && (kind.indices() == 0 || s.index == index) && tick >= *a && tick < *b)
            .map(|x| &x.0)
    }

    /// Whether any fault of `kind` is active at `tick`.
    pub fn any(&self, kind: FaultKind, tick: u64) -> bool {
        self.specs.iter().any(|(s, a, b)| s.kind == kind && tick >= *a && tick < *b)
    }

    /// The first tick any fault begins.
    pub fn first_tick(&self) -> Option<u64> {
        self.specs.iter().map(|x| x.1).min()
    }
}
