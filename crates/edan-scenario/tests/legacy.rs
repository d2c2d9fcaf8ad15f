//! A recording made before recordings carried the robot's description (main at 0d665ef:
//! `tests/fixtures/pre_issue16_door.mcap`, the first 1.2 s of the door scenario with its
//! door detection, made with `edan sim run tests/fixtures/pre_issue16_door.scenario.toml`)
//! still replays bit for bit once its metadata is upgraded, and reports the same metrics as
//! the old `edan report` printed (`pre_issue16_door.report.json`). The robot program alone
//! refuses it and says why.

use edan_runtime::replay;
use std::path::Path;

fn fixture(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tests/fixtures").join(name)
}

#[test]
fn an_old_recording_replays_bit_for_bit_after_its_metadata_is_upgraded() {
    let rec = replay::read(&fixture("pre_issue16_door.mcap")).unwrap();
    assert!(edan_scenario::legacy::is_legacy(&rec.info));
    let e = replay::controller_for(&rec.info).err().expect("the runtime alone cannot rebuild it").to_string();
    assert!(e.contains("URDF") && e.contains("edan replay"), "{e}");
    let mut up = rec.clone();
    up.info = edan_scenario::legacy::upgrade(&rec.info).unwrap();
    assert!(!edan_scenario::legacy::is_legacy(&up.info));
    assert!(up.info.config_toml.contains("[hardware.chair_map]") && !up.info.urdf.is_empty());
    let v = replay::verify(&up).unwrap();
    assert!(v.divergence.is_none(), "{:?}", v.divergence);
    assert_eq!(v.ticks, 1200);
    assert_eq!(up.door.len(), 1, "the recorded detection is replayed into its tick");
    // A changed hardware description is seen: the replay diverges when the controller's
    // chair map is not the one the run had.
    let mut other = up.clone();
    other.info.config_toml = other.info.config_toml.replace("max_forward = 1.0", "max_forward = 1.1");
    assert!(other.info.config_toml != up.info.config_toml);
    let v = replay::verify(&other).unwrap();
    assert!(v.divergence.is_some(), "the chair map enters the command");
}

#[test]
fn an_old_recording_reports_what_it_reported() {
    let mut rec = replay::read(&fixture("pre_issue16_door.mcap")).unwrap();
    rec.info = edan_scenario::legacy::upgrade(&rec.info).unwrap();
    let now = edan_scenario::report::report(&rec);
    let then: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(fixture("pre_issue16_door.report.json")).unwrap()).unwrap();
    let then = then["metrics"].as_object().unwrap();
    // Every metric it had, the same; those of the seated person's ground truth, added since,
    // are unknown for it, never a made-up zero.
    for k in ["min_arm_user_distance_m", "max_user_contact_force_n", "max_chair_contact_force_n"] {
        assert!(!then.contains_key(k) && !now[k].is_finite(), "{k}: {} for a recording that did not carry it", now[k]);
    }
    assert!(now.len() > then.len());
    for (k, v) in then {
        let a = now[k];
        match v.as_f64() {
            Some(b) => assert!(a == b || (a - b).abs() <= 1e-12 * b.abs().max(1.0), "{k}: {a} now, {b} then"),
            None => assert!(!a.is_finite(), "{k}: {a} now, null then"),
        }
    }
}
