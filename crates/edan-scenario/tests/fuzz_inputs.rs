//! Property tests (the fuzz targets of the file parsers and the MCAP reader, run with a
//! fixed budget): hostile configuration, scene, task and scenario files and damaged
//! recordings give a clear error or a valid result, never a panic, a hang or an abort.

use edan_runtime::config::EdanConfig;
use edan_runtime::replay;
use edan_scenario::scenario::{self, LoadedScenario};
use edan_sim::scene::Scene;
use proptest::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

fn asset(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets").join(rel)
}

fn read(rel: &str) -> String {
    std::fs::read_to_string(asset(rel)).unwrap()
}

/// Line-level mutations of a TOML file: a value made hostile, a line dropped or doubled, a
/// key renamed, a table nested deeply.
#[derive(Clone, Debug)]
enum Edit {
    Value(usize, &'static str),
    Drop(usize),
    Double(usize),
    Rename(usize),
    Byte(usize, u8),
}

const HOSTILE: [&str; 14] = [
    "nan",
    "inf",
    "-inf",
    "1e308",
    "-1e308",
    "-1",
    "0",
    "\"x\"",
    "[]",
    "[1, 2]",
    "{}",
    "true",
    "18446744073709551615",
    "[[[[[[[[1]]]]]]]]",
];

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<usize>(), prop::sample::select(HOSTILE.to_vec())).prop_map(|(i, v)| Edit::Value(i, v)),
        any::<usize>().prop_map(Edit::Drop),
        any::<usize>().prop_map(Edit::Double),
        any::<usize>().prop_map(Edit::Rename),
        (any::<usize>(), any::<u8>()).prop_map(|(i, b)| Edit::Byte(i, b)),
    ]
}

fn apply(text: &str, edits: &[Edit]) -> String {
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    for e in edits {
        let n = lines.len().max(1);
        match *e {
            Edit::Value(i, v) => {
                let l = &mut lines[i % n];
                if let Some(eq) = l.find('=') {
                    *l = format!("{}= {v}", &l[..eq]);
                }
            }
            Edit::Drop(i) => {
                lines.remove(i % n);
            }
            Edit::Double(i) => {
                let l = lines[i % n].clone();
                lines.insert(i % n, l);
            }
            Edit::Rename(i) => {
                let l = &mut lines[i % n];
                if let Some(eq) = l.find('=') {
                    *l = format!("unknown_key {}", &l[eq..]);
                }
            }
            Edit::Byte(i, b) => {
                let l = &mut lines[i % n];
                let mut bytes = l.clone().into_bytes();
                if !bytes.is_empty() {
                    let k = i % bytes.len();
                    bytes[k] = b;
                }
                *l = String::from_utf8_lossy(&bytes).into_owned();
            }
        }
        if lines.is_empty() {
            lines.push(String::new());
        }
    }
    lines.join("\n")
}

/// A short recorded run (0.4 s of manual driving), made once.
fn recording() -> &'static [u8] {
    static REC: OnceLock<Vec<u8>> = OnceLock::new();
    REC.get_or_init(|| {
        let text = "name = \"fuzz\"\nscene = \"../scenes/open_floor.toml\"\nduration = 0.4\n[[script]]\nat = 0.1\nmode = \"manual-base\"\n[[script]]\nat = 0.1\naxes = [0.5, 0.0, 0.0]\n";
        let sc = LoadedScenario::parse(text, &asset("scenarios/fuzz.toml")).unwrap();
        let path = std::env::temp_dir().join(format!("edan-fuzz-{}.mcap", std::process::id()));
        scenario::run(&sc, None, Some(&path), &mut |_| {}).unwrap();
        let b = std::fs::read(&path).unwrap();
        std::fs::remove_file(&path).ok();
        b
    })
}

/// The fuzz budget: `n` cases in the test suite, times `EDAN_FUZZ_SCALE` for a longer campaign
/// (RELIABILITY.md).
fn budget(n: u32) -> u32 {
    let scale: u32 = std::env::var("EDAN_FUZZ_SCALE").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    n.saturating_mul(scale.max(1))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: budget(4000), failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn hostile_config_files_are_errors_not_panics(es in prop::collection::vec(edit(), 1..5)) {
        let _ = EdanConfig::parse(&apply(&read("edan.toml"), &es), "edan.toml");
    }

    #[test]
    fn hostile_scene_files_are_errors_not_panics(es in prop::collection::vec(edit(), 1..5)) {
        let _ = Scene::parse(&apply(&read("scenes/door.toml"), &es), "door.toml");
    }

    #[test]
    fn hostile_task_files_are_errors_not_panics(es in prop::collection::vec(edit(), 1..5)) {
        let _ = edan_control::TaskSpec::parse(&apply(&read("tasks/door.toml"), &es), "door.toml");
    }

    #[test]
    fn hostile_scenario_files_are_errors_not_panics(es in prop::collection::vec(edit(), 1..5)) {
        let _ = LoadedScenario::parse(&apply(&read("scenarios/door.toml"), &es), &asset("scenarios/door.toml"));
    }
}

proptest! {
    #![proptest_config(ProptestConfig { cases: budget(2000), failure_persistence: None, ..ProptestConfig::default() })]

    /// Damaged recordings: cut anywhere, bytes flipped anywhere. Reading gives an error or the
    /// messages before the damage; what it gives replays and reports without a panic.
    #[test]
    fn damaged_recordings_read_to_the_damage(cut in any::<usize>(), flips in prop::collection::vec((any::<usize>(), any::<u8>()), 0..4)) {
        let mut b = recording().to_vec();
        b.truncate(8 + cut % (b.len() - 7));
        for (i, x) in flips {
            let k = i % b.len();
            b[k] ^= x | 1;
        }
        if let Ok(rec) = replay::read_bytes(&b, "damaged.mcap") {
            let _ = edan_scenario::report::report(&rec);
            if rec.sensor.len() % 7 == 0 {
                let _ = replay::verify(&rec);
            }
        }
    }
}

#[test]
fn deep_nesting_and_huge_files_are_errors() {
    let deep = format!("[daemon]\nperiod_ns = {}{}", "[".repeat(100_000), "]".repeat(100_000));
    assert!(EdanConfig::parse(&deep, "deep.toml").is_err());
    let deep = format!("name = \"x\"\nscene = \"s\"\nduration = 1.0\nscript = {}{}", "[".repeat(100_000), "]".repeat(100_000));
    assert!(LoadedScenario::parse(&deep, Path::new("deep.toml")).is_err());
    let inline = format!("a = {}1{}", "{b = ".repeat(50_000), "}".repeat(50_000));
    assert!(Scene::parse(&inline, "deep.toml").is_err());
    // Not MCAP, empty, only the magic.
    assert!(replay::read_bytes(b"", "e.mcap").unwrap_err().to_string().contains("not an MCAP file"));
    assert!(replay::read_bytes(b"PK\x03\x04 zip", "z.mcap").unwrap_err().to_string().contains("not an MCAP file"));
    let _ = replay::read_bytes(&recording()[..8], "magic.mcap");
}

/// A sensor value: usually plausible, sometimes hostile.
fn value(plausible: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        8 => -plausible..plausible,
        1 => prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308, -1e308, 0.0, 1e-320]),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig { cases: budget(1000), failure_persistence: None, ..ProptestConfig::default() })]

    /// The fuzz target of the controller: sequences of sensor frames and 3D inputs with
    /// hostile values (NaN, ±inf, huge, jumping encoders, random modes and events) never make
    /// it panic, and no non-finite value or out-of-limit torque reaches an actuator.
    #[test]
    fn hostile_sensor_streams_never_reach_the_actuators(
        frames in prop::collection::vec((prop::collection::vec(value(3.0), 24), prop::collection::vec(value(1.5), 3), any::<[u32; 2]>(), any::<u8>(), (0u8..14, any::<u8>(), any::<u8>())), 20..120)
    ) {
        use edan_runtime::messages::*;
        static SC: OnceLock<LoadedScenario> = OnceLock::new();
        let sc = SC.get_or_init(|| LoadedScenario::load(asset("scenarios/manual_drive.toml")).unwrap());
        let cfg = &sc.config;
        let mut ctl = sc.controller().unwrap();
        let limits = cfg.control.supervisor.tau_max;
        for (k, (arm, axes, counts, level, ev)) in frames.into_iter().enumerate() {
            let stamp = edan_hw::Stamp::at_tick(k as u64, 1_000_000);
            let mut s = edan_hw::SensorFrame { stamp, ..Default::default() };
            s.encoders.stamp = stamp;
            s.encoders.counts = counts;
            s.arm.stamp = stamp;
            s.arm.q.copy_from_slice(&arm[..8]);
            s.arm.dq.copy_from_slice(&arm[8..16]);
            s.arm.tau_sensed.copy_from_slice(&arm[16..24]);
            s.head_switch.level = level & 1;
            s.hand.state = level >> 6;
            let input = edan_hw::InputFrame { stamp, axes: [axes[0], axes[1], axes[2]], valid: 1, ..Default::default() };
            let mut events = EventFrame::default();
            let (ev, raw_kind, raw_arg) = ev;
            let e = match ev {
                0 => Some(Event::new(EventKind::SetMode, Mode::ManualBase as u8)),
                1 => Some(Event::new(EventKind::SetMode, Mode::WholeBody as u8)),
                2 => Some(Event::new(EventKind::SetMode, Mode::Following as u8)),
                3 => Some(Event::new(EventKind::TaskStart, 1)),
                4 => Some(Event::new(EventKind::Reset, 0)),
                5 => Some(Event::new(EventKind::SetMode, Mode::ManualArm as u8)),
                // Any code and argument, as a buggy client could send them.
                12 | 13 => Some(Event { kind: raw_kind, arg: raw_arg, reserved: [0; 6] }),
                _ => None,
            };
            if let Some(e) = e {
                // Raw events go in unchecked, as from a damaged recording: the controller checks again.
                if ev >= 12 || ctl.validate(&e).is_ok() {
                    events.push(e);
                }
            }
            let c = *ctl.tick(&s, &input, &events);
            prop_assert!(c.arm.tau.iter().all(|t| t.is_finite()), "tick {k}: torque {:?}", c.arm.tau);
            prop_assert!(c.arm.tau.iter().zip(&limits).all(|(t, l)| t.abs() <= *l), "tick {k}: beyond a joint limit");
            prop_assert!(c.analog.volts.iter().all(|v| v.is_finite()), "tick {k}: volts {:?}", c.analog.volts);
        }
    }
}
