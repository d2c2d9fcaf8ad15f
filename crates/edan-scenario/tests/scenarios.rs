//! The packaged scenarios run through the composed controller on the simulated EDAN and meet
//! their expectations; the same scenario and seed give identical payloads on every channel
//! (except `/loop`, which measures the machine); replay reproduces every command and state
//! bit for bit and finds a planted divergence; bad scenario files name the key.

use edan_runtime::replay;
use edan_scenario::scenario::{self, LoadedScenario};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn asset(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets").join(rel)
}

/// A file in the temp dir, unique to this process and name (tests run in parallel).
fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("edan-test-{}-{name}", std::process::id()))
}

fn payloads(path: &Path) -> BTreeMap<String, Vec<Vec<u8>>> {
    let buf = std::fs::read(path).unwrap();
    let mut out: BTreeMap<String, Vec<Vec<u8>>> = BTreeMap::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        out.entry(m.channel.topic.clone()).or_default().push(m.data.to_vec());
    }
    out
}

#[test]
fn packaged_scenarios_meet_their_expectations() {
    for name in ["manual_drive", "whole_body_reach", "following", "odometry", "door_sequential", "velocity_tracking"] {
        let sc = LoadedScenario::load(asset(&format!("scenarios/{name}.toml"))).unwrap();
        let out = scenario::run(&sc, None, None, &mut |_| {}).unwrap();
        for c in &out.checks {
            println!("{name}: {} = {:.5} ({})", c.metric, c.value, if c.passed { "ok" } else { "FAIL" });
        }
        assert!(out.passed, "{name} failed its expectations");
    }
}

/// The person in the seat (RELIABILITY.md, protection): a user driving the hand at full
/// input toward the chest, the head and the lap in manual-arm mode, and back toward the body in
/// whole-body mode, and toward the chair's side, keeps every part of the arm outside the
/// margin (ground truth) with no contact and no fault; without the protection the same
/// commands end in contact, and the simulated person and chair stop the arm.
#[test]
fn protection_scenarios_keep_the_margin_and_without_it_the_arm_hits_the_user_and_the_chair() {
    for name in ["protect_chest", "protect_head", "protect_lap", "protect_whole_body", "protect_chair"] {
        let sc = LoadedScenario::load(asset(&format!("scenarios/{name}.toml"))).unwrap();
        let out = scenario::run(&sc, None, None, &mut |_| {}).unwrap();
        for c in &out.checks {
            println!("{name}: {} = {:.5} ({})", c.metric, c.value, if c.passed { "ok" } else { "FAIL" });
        }
        assert!(out.passed, "{name} failed its expectations");
        // The controller's own estimate (its conservative volumes) is never above the truth
        // by more than the difference of the two geometries (the hand's bounding capsule).
        let (own, truth) = (out.metrics["min_user_distance_m"], out.metrics["min_arm_user_distance_m"]);
        println!("{name}: controller's estimate {own:.4} m, ground truth {truth:.4} m");
        assert!(own <= truth + 1e-3, "{name}: the controller thinks the arm is farther than it is");
    }
    let off = |name: &str| {
        let text = std::fs::read_to_string(asset(&format!("scenarios/{name}.toml"))).unwrap()
            + "\n[control.protection]\nenabled = false\n[control.contact]\nenabled = false\n";
        // The contact stop off too: the protection's evidence, not the stop's (which would
        // stop the hand once the person's body pushes back).
        let sc = LoadedScenario::parse(&text, &asset(&format!("scenarios/{name}_off.toml"))).unwrap();
        scenario::run(&sc, None, None, &mut |_| {}).unwrap()
    };
    let out = off("protect_chest");
    let (d, f) = (out.metrics["min_arm_user_distance_m"], out.metrics["max_user_contact_force_n"]);
    // The hand's impedance pushes at most k_trans times the target's lead (800 N/m · 0.08 m =
    // 64 N); the person's tissue and the hand's pads in series (11.1 N/mm) stop it within
    // 64 N / 11.1 N/mm = 5.8 mm: it does not pass through (twice that for the elbow's share).
    println!("protection off, chest: arm–user {d:.4} m, contact {f:.1} N");
    assert!(d < 0.0 && f > 0.0, "without the protection the hand reaches the person: {d} m, {f} N");
    assert!(d > -0.0115, "the simulated person stops the arm: {d} m deep");
    let out = off("protect_chair");
    let f = out.metrics["max_chair_contact_force_n"];
    println!("protection off, chair: arm–chair contact {f:.1} N");
    assert!(f > 10.0, "without the protection the arm presses on the chair: {f} N");
}

/// Unexpected contact (RELIABILITY.md, contact): the hand pushed into a cabinet in manual-arm
/// and in whole-body mode, and the chair driven with the hand into it, stop the robot with the
/// hand backed off and nothing left pressing; with the check off the hand keeps pressing.
#[test]
fn contact_scenarios_stop_and_back_off_and_without_the_check_the_hand_keeps_pressing() {
    for name in ["contact_hand", "contact_whole_body", "contact_drive"] {
        let sc = LoadedScenario::load(asset(&format!("scenarios/{name}.toml"))).unwrap();
        let out = scenario::run(&sc, None, None, &mut |_| {}).unwrap();
        for c in &out.checks {
            println!("{name}: {} = {:.5} ({})", c.metric, c.value, if c.passed { "ok" } else { "FAIL" });
        }
        assert!(out.passed, "{name} failed its expectations");
    }
    let text = std::fs::read_to_string(asset("scenarios/contact_hand.toml")).unwrap() + "\n[control.contact]\nenabled = false\n";
    let sc = LoadedScenario::parse(&text, &asset("scenarios/contact_hand_off.toml")).unwrap();
    let out = scenario::run(&sc, None, None, &mut |_| {}).unwrap();
    let (stop, f) = (out.metrics["contact_stop_joint"], out.metrics["final_world_force_n"]);
    println!("contact check off: stop {stop}, final force {f:.1} N");
    // The impedance keeps pushing k_trans times the target's lead (up to 64 N).
    assert!(stop == 0.0 && f > 40.0, "without the check the hand keeps pressing: {f} N");
}

#[test]
fn same_seed_same_payloads_and_replay_is_bit_exact() {
    let sc = LoadedScenario::load(asset("scenarios/manual_drive.toml")).unwrap();
    let (a, b, c) = (tmp("a.mcap"), tmp("b.mcap"), tmp("c.mcap"));
    scenario::run(&sc, Some(3), Some(&a), &mut |_| {}).unwrap();
    scenario::run(&sc, Some(3), Some(&b), &mut |_| {}).unwrap();
    scenario::run(&sc, Some(4), Some(&c), &mut |_| {}).unwrap();
    let (pa, pb, pc) = (payloads(&a), payloads(&b), payloads(&c));
    assert_eq!(pa.keys().collect::<Vec<_>>(), pb.keys().collect::<Vec<_>>());
    for (topic, msgs) in &pa {
        if topic == "/loop" {
            continue;
        }
        assert_eq!(msgs.len(), pb[topic].len(), "{topic}: message count");
        assert!(msgs == &pb[topic], "{topic}: payloads differ between two runs with the same seed");
    }
    assert!(pa["/sensor"].len() == 12_000 && pa["/command"].len() == 12_000);
    assert!(pa["/sensor"] != pc["/sensor"], "another seed gives other sensor noise");

    let rec = replay::read(&a).unwrap();
    assert!(rec.finished && rec.truncated.is_none());
    let r = replay::verify(&rec).unwrap();
    assert_eq!(r.ticks, 12_000);
    assert!(r.divergence.is_none(), "{:?}", r.divergence);

    // A planted one-ulp change in one recorded command is found, at its tick and field.
    let mut bad = rec.clone();
    bad.command[5000].arm.tau[2] = f64::from_bits(bad.command[5000].arm.tau[2].to_bits() + 1);
    let d = replay::verify(&bad).unwrap().divergence.expect("a divergence");
    assert_eq!((d.tick, d.topic.as_str(), d.field.as_str()), (5000, "/command", "arm_tau[2]"));
    // So is an input that differs from what the controller saw.
    let mut bad = rec.clone();
    bad.input[7000].axes[0] += 0.5;
    let d = replay::verify(&bad).unwrap().divergence.expect("a divergence");
    assert_eq!(d.tick, 7000);
    for p in [a, b, c] {
        std::fs::remove_file(p).ok();
    }
}

#[test]
fn a_truncated_recording_reads_to_its_last_complete_chunk() {
    let sc = LoadedScenario::load(asset("scenarios/following.toml")).unwrap();
    let p = tmp("t.mcap");
    scenario::run(&sc, None, Some(&p), &mut |_| {}).unwrap();
    let full = std::fs::read(&p).unwrap();
    let cut = tmp("cut.mcap");
    std::fs::write(&cut, &full[..full.len() * 6 / 10]).unwrap();
    let rec = replay::read(&cut).unwrap();
    assert!(!rec.finished && rec.truncated.is_some());
    let n = rec.state.len();
    assert!(n > 3000 && n < 9000, "{n} ticks survive");
    let r = replay::verify(&rec).unwrap();
    assert!(r.divergence.is_none() && r.ticks as usize >= n - 1);
    let e = replay::read(&tmp("nope.mcap")).unwrap_err().to_string();
    assert!(e.contains("nope.mcap"), "{e}");
    std::fs::write(tmp("garbage.mcap"), b"this is not a recording").unwrap();
    let e = replay::read(&tmp("garbage.mcap")).unwrap_err().to_string();
    assert!(e.contains("not an MCAP file"), "{e}");
    for n in ["t.mcap", "cut.mcap", "garbage.mcap"] {
        std::fs::remove_file(tmp(n)).ok();
    }
}

#[test]
fn bad_scenarios_name_the_key() {
    let base = std::fs::read_to_string(asset("scenarios/manual_drive.toml")).unwrap();
    let path = asset("scenarios/x.toml");
    let err = |text: &str| LoadedScenario::parse(text, &path).unwrap_err().to_string();
    let e = err(&base.replace("mode = \"manual-base\"", "mode = \"turbo\""));
    assert!(e.contains("script[0].mode") && e.contains("turbo"), "{e}");
    let e = err(&base.replace("axes = [0.6, 0.0, 0.0]", "axes = [nan, 0.0, 0.0]"));
    assert!(e.contains("script[1].axes"), "{e}");
    let e = err(&base.replace("metric = \"fault\"", "metric = \"happiness\""));
    assert!(e.contains("expect[5].metric") && e.contains("happiness"), "{e}");
    let e = err(&base.replace("duration = 12.0", "duration = -1"));
    assert!(e.contains("duration"), "{e}");
    let e = err(&base.replace("duration = 12.0", "duration = 12.0\nspeed = 3"));
    assert!(e.contains("speed"), "{e}");
    let e = err(&base.replace("at = 11.0", "at = 1.0"));
    assert!(e.contains("time order"), "{e}");
    let e = err(&base.replace("open_floor.toml", "missing.toml"));
    assert!(e.contains("missing.toml"), "{e}");
    let e = err(&base.replace("event = \"estop\"", "event = \"explode\""));
    assert!(e.contains("script[7].event"), "{e}");
}

#[test]
fn the_door_task_succeeds_is_deterministic_and_replays_bit_exact() {
    let sc = LoadedScenario::load(asset("scenarios/door.toml")).unwrap();
    let (a, b) = (tmp("door_a.mcap"), tmp("door_b.mcap"));
    let out = scenario::run(&sc, None, Some(&a), &mut |_| {}).unwrap();
    for c in &out.checks {
        println!("door: {} = {:.4} ({})", c.metric, c.value, if c.passed { "ok" } else { "FAIL" });
    }
    println!("door: task {:.1} s, peak contact {:.1} N", out.metrics["task_time_s"], out.metrics["max_contact_force_n"]);
    assert!(out.passed, "the door scenario failed its expectations");
    scenario::run(&sc, None, Some(&b), &mut |_| {}).unwrap();
    let (pa, pb) = (payloads(&a), payloads(&b));
    for topic in ["/state", "/command", "/sensor", "/door", "/ground_truth"] {
        assert!(pa[topic] == pb[topic], "{topic}: payloads differ between two runs with the same seed");
    }
    assert_eq!(pa["/door"].len(), 2, "two door detections taken: `detect`'s and `look`'s");
    let rec = replay::read(&a).unwrap();
    assert_eq!(rec.info.tasks_toml.len(), sc.config.task_specs.len(), "the task files travel with the recording");
    assert!(rec.info.tasks_toml[1].contains("out_of_reach") && !rec.info.tasks_toml[1].contains("extends"), "recorded resolved");
    // `open` and `push` follow the hand with the chair, never faster than their v_max (0.15 m/s).
    for state in ["open", "push"] {
        let i = sc.config.task_specs[0].state_index(state).unwrap() + 1;
        let v = rec.state.iter().filter(|s| s.task == 1 && usize::from(s.task_state) == i).map(|s| s.eta_ref[0]);
        let v_peak = v.fold(f64::NEG_INFINITY, f64::max);
        assert!(v_peak > 0.05 && v_peak <= 0.15, "the chair's speed in `{state}` peaks at {v_peak} m/s");
    }
    // The grasp carries torque: the hand turned with the lever and the leaf, and the hold's
    // torque stayed below its breakaway (the lever never turned out of the hand).
    let t_max = out.metrics["max_hand_torque_nm"];
    assert!(t_max > 0.5 && t_max < sc.scene.grasp.breakaway_torque, "the grasp's torque peaked at {t_max} N·m");
    let r = replay::verify(&rec).unwrap();
    assert!(r.divergence.is_none(), "{:?}", r.divergence);
    // Without the recorded detection the replayed controller never leaves `detect`: the
    // estimate is an input like any other.
    let mut blind = rec.clone();
    blind.door.clear();
    assert!(replay::verify(&blind).unwrap().divergence.is_some());
    for p in [a, b] {
        std::fs::remove_file(p).ok();
    }
}

#[test]
fn the_door_task_succeeds_at_opposite_corners_of_the_sweep_ranges() {
    use edan_scenario::sweep::Variation;
    let sc = LoadedScenario::load(asset("scenarios/door.toml")).unwrap();
    let deg = 10f64.to_radians();
    let corners = [
        Variation {
            index: 0,
            seed: 11,
            shift: [0.3, 0.2],
            yaw: deg,
            noise_at_1m: 0.006,
            hinge_friction: 2.0,
            closer_torque: 0.0,
            width: 1.05,
            handle_height: 1.05,
            door: true,
            plant: false,
        },
        Variation {
            index: 1,
            seed: 12,
            shift: [-0.3, -0.2],
            yaw: -deg,
            noise_at_1m: 0.002,
            hinge_friction: 0.5,
            closer_torque: 0.0,
            width: 0.93,
            // Not the range's low end: levers below ~0.88 m are grasped but not opened yet
            // (the arm's body meets the leaf in `open`, ARCHITECTURE.md "Doors it was not told
            // about").
            handle_height: 0.95,
            door: true,
            plant: false,
        },
    ];
    // The variation moves walls and door rigidly, the wall beyond the free edge with the
    // leaf's width: the hinge-side wall keeps its place at the hinge.
    let mut moved = sc.scene.clone();
    corners[0].apply(&mut moved).unwrap();
    let (d0, d1) = (sc.scene.door.as_ref().unwrap(), moved.door.as_ref().unwrap());
    let gap = |s: &edan_sim::scene::Scene| {
        let d = s.door.as_ref().unwrap();
        let w = &s.walls[0];
        (w.center[0] - d.hinge[0]).hypot(w.center[1] - d.hinge[1])
    };
    assert!((gap(&sc.scene) - gap(&moved)).abs() < 1e-12);
    assert!((d1.along[1].atan2(d1.along[0]) - d0.along[1].atan2(d0.along[0]) - deg).abs() < 1e-12);
    let outs: Vec<_> = std::thread::scope(|s| {
        let hs: Vec<_> = corners
            .iter()
            .map(|v| {
                let sc = &sc;
                s.spawn(move || {
                    let mut one = sc.clone();
                    v.apply(&mut one.scene).unwrap();
                    scenario::run(&one, Some(v.seed), None, &mut |_| {}).unwrap()
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    });
    for (v, out) in corners.iter().zip(&outs) {
        let failed: Vec<_> = out.checks.iter().filter(|c| !c.passed).map(|c| format!("{} = {}", c.metric, c.value)).collect();
        println!(
            "corner {:?}: task {:.1} s, past door {:.2} m, failed {failed:?}",
            v.shift, out.metrics["task_time_s"], out.metrics["chair_past_door_m"]
        );
        assert!(out.passed, "corner {v:?} failed: {failed:?}; phases {:?}", out.phases);
    }
}

#[test]
fn the_door_task_without_a_door_gives_up_safely() {
    // The door task on the open floor: perception finds no door in the images, the task
    // ends in its failure state after its timeout, the chair never moves, nothing faults.
    let text = r#"
name = "no_door"
scene = "../scenes/open_floor.toml"
duration = 5.0
[[script]]
at = 0.2
event = "task-door"
[[expect]]
metric = "task_success"
max = 0
"#;
    let mut sc = LoadedScenario::parse(text, &asset("scenarios/no_door.toml")).unwrap();
    sc.scene.camera.enabled = true; // the open floor has a camera too: it just sees no door
    let out = scenario::run(&sc, None, None, &mut |_| {}).unwrap();
    let states: Vec<&str> = out.phases.iter().map(|p| p.2.as_str()).collect();
    println!("phases {states:?}, perception failures {:?}", out.perception_failures);
    assert_eq!(states, ["detect", "no_door"]);
    assert!(out.perception_failures.0 > 10, "every image was tried: {:?}", out.perception_failures);
    // ...while the task looked (its `detect` state, 3 s), and not after it gave up: the same
    // run twice as long tries no more images.
    let mut longer = sc.clone();
    longer.scenario.duration = 10.0;
    let again = scenario::run(&longer, None, None, &mut |_| {}).unwrap();
    assert_eq!(again.perception_failures.0, out.perception_failures.0, "retried after the task ended");
    assert!(
        out.perception_failures.1.contains("no door plane") || out.perception_failures.1.contains("no vertical door plane"),
        "{:?}",
        out.perception_failures
    );
    assert!(out.metrics["chair_path_m"] < 0.01 && out.metrics["fault"] == 0.0);
    assert!(out.passed);
}

#[test]
fn a_one_minute_soak_cycles_every_mode_without_faults_or_drops() {
    // The hour-long soak is `edan soak --minutes 60` (RELIABILITY.md); one cycle here.
    let rec = tmp("soak.mcap");
    let (rows, out) = edan_scenario::soak::run(1, None, Some(&rec), &mut |_| {}).unwrap();
    assert_eq!(rows.len(), 1);
    assert_eq!((rows[0].ticks, rows[0].record_drops, rows[0].fault), (60_000, 0, 0));
    assert!(out.passed && out.record.as_ref().unwrap().ticks == 60_000);
    let r = replay::read(&rec).unwrap();
    let modes: std::collections::BTreeSet<u8> = r.state.iter().map(|s| s.mode).collect();
    assert_eq!(modes.len(), 6, "hold, manual-arm, manual-base, whole-body, following, task: {modes:?}");
    assert!(r.state.iter().any(|s| s.estop == 1) && r.state.last().unwrap().estop == 0);
    std::fs::remove_file(&rec).ok();
}

#[test]
fn fig5_gain_scheduling_tracks_better_than_the_fixed_low_speed_gains() {
    let run = |name: &str| {
        let sc = LoadedScenario::load(asset(&format!("scenarios/{name}.toml"))).unwrap();
        let out = scenario::run(&sc, None, None, &mut |_| {}).unwrap();
        assert!(out.passed, "{name}: {:?}", out.checks);
        (out.metrics["velocity_rms_forward"], out.metrics["velocity_rms_angular"])
    };
    let (sv, sw) = run("velocity_tracking");
    let (fv, fw) = run("velocity_tracking_fixed");
    println!("scheduled: {sv:.4} m/s, {sw:.4} rad/s; fixed: {fv:.4} m/s, {fw:.4} rad/s (paper: 0.0071, 0.0163)");
    assert!(sv < fv && sw < fw, "scheduling beats the fixed low-speed gains on both axes");
    // The fixed run's [control] table really replaced the gains (recorded config differs).
    let a = LoadedScenario::load(asset("scenarios/velocity_tracking.toml")).unwrap();
    let b = LoadedScenario::load(asset("scenarios/velocity_tracking_fixed.toml")).unwrap();
    assert_eq!(b.config.control.velocity.high, a.config.control.velocity.low);
    assert_ne!(a.config.text, b.config.text);
}

#[test]
fn a_plant_the_controller_does_not_know_changes_the_world_as_physics_says() {
    // Drive tyres 2 % larger than the URDF says: the controller drives by its encoders and
    // its model's radius, so the chair covers 2 % more floor on the same path (the oracle is
    // rolling kinematics, s = r φ; slip moves it by well under 0.5 %).
    let sc = LoadedScenario::load(asset("scenarios/odometry.toml")).unwrap();
    let mut big = sc.clone();
    big.scene.plant.wheel_radius_scale = edan_sim::plant::Spread::Value(1.02);
    let (a, b) = std::thread::scope(|s| {
        let (sc, big) = (&sc, &big);
        let a = s.spawn(move || scenario::run(sc, None, None, &mut |_| {}).unwrap());
        let b = s.spawn(move || scenario::run(big, None, None, &mut |_| {}).unwrap());
        (a.join().unwrap(), b.join().unwrap())
    });
    let ratio = b.metrics["chair_path_m"] / a.metrics["chair_path_m"];
    println!("true path {:.3} m vs {:.3} m: ratio {ratio:.4}", b.metrics["chair_path_m"], a.metrics["chair_path_m"]);
    assert!((ratio - 1.02).abs() < 0.005, "ratio {ratio}");
    assert!(b.metrics["odometry_drift_per_m"] > a.metrics["odometry_drift_per_m"] + 0.005, "the odometry does not know the tyres");
    // A sweep over plants gives each run its own robot, drawn from its seed alone.
    let r = edan_scenario::sweep::Ranges { vary_door: false, plants: true, ..Default::default() };
    let (v1, v2) = (edan_scenario::sweep::Variation::draw(1, 5, &r), edan_scenario::sweep::Variation::draw(2, 5, &r));
    let (mut s1, mut s1b, mut s2) = (sc.scene.clone(), sc.scene.clone(), sc.scene.clone());
    v1.apply(&mut s1).unwrap();
    v1.apply(&mut s1b).unwrap();
    v2.apply(&mut s2).unwrap();
    assert!(!s1.plant.is_nominal());
    let (p1, p1b, p2) = (s1.plant.draw(s1.sim.seed), s1b.plant.draw(s1b.sim.seed), s2.plant.draw(s2.sim.seed));
    assert_eq!(p1, p1b);
    assert_ne!(p1, p2);
    // The door fields are left alone when only plants vary.
    assert_eq!(format!("{:?}", s1.walls), format!("{:?}", sc.scene.walls));
}

#[test]
fn calibrating_a_chair_finds_its_tyres_and_cuts_its_odometry_drift() {
    // A chair drawn from the typical spread (tyres 1.0020 and 0.9961 of the URDF's, track
    // 1.0062, its R-net programmed otherwise than the configuration says): the odometry
    // calibration's five runs, read off the floor at their ends only, find the ratio of the
    // two tyres (pure kinematics: a slip the same on both sides cancels) to 1e-3 of it; with
    // the input map calibrated after it (as `edan plants --calibrate` does), Fig. 4's drift
    // on that chair falls to a third of what it was. What is left is the slip of the
    // scenario's curves, which no calibration of radii removes; the paper's 1 cm/m is met in
    // the median over 20 chairs (BENCHMARKS.md), not on every chair.
    let mut sc = LoadedScenario::load(asset("scenarios/odometry.toml")).unwrap();
    let r = edan_scenario::sweep::Ranges { vary_door: false, plants: true, ..Default::default() };
    let v = edan_scenario::sweep::Variation::draw(4, 1, &r);
    v.apply(&mut sc.scene).unwrap();
    assert_eq!(v.seed, 5);
    let truth = sc.scene.plant.draw(v.seed);
    let (cal, _) = edan_scenario::calibrate::calibrate_in_sim(&sc, Some(v.seed)).unwrap();
    let (found, real) = (cal.wheel_radius_scale[0] / cal.wheel_radius_scale[1], truth.wheel_radius[0] / truth.wheel_radius[1]);
    println!("calibration {cal:?}; tyre ratio {found:.5} (truth {real:.5})");
    assert!((found - real).abs() < 1e-3, "{found} vs {real}");
    let mut calibrated = sc.clone();
    calibrated.config = sc.config.with_odometry_calibration(&cal, "calibrated").unwrap();
    let (map, _) = edan_scenario::chair_calibration::calibrate_in_sim(&calibrated, v.seed).unwrap();
    calibrated.config = calibrated.config.with_chair_map(&map, "calibrated").unwrap();
    let (a, b) = std::thread::scope(|s| {
        let (sc, calibrated) = (&sc, &calibrated);
        let a = s.spawn(move || scenario::run(sc, Some(v.seed), None, &mut |_| {}).unwrap());
        let b = s.spawn(move || scenario::run(calibrated, Some(v.seed), None, &mut |_| {}).unwrap());
        (a.join().unwrap(), b.join().unwrap())
    });
    let (before, after) = (a.metrics["odometry_drift_per_m"], b.metrics["odometry_drift_per_m"]);
    println!("drift {before:.4} → {after:.4} per metre");
    assert!(before > 0.02 && after < before / 3.0, "{before} → {after}");
}

#[test]
fn calibrating_a_chair_identifies_its_input_map_from_the_encoders() {
    // Three chairs drawn from the typical spread (their R-nets programmed otherwise than the
    // configuration says). The staircase reads each level's steady speed from the encoders
    // alone. The chair's own wheel loops explain the one-sided errors: they start the chair
    // only once their torque breaks it away (the deadband found later, never earlier, by at
    // most 0.03 of deflection) and lose speed to rolling resistance and scrub, more at speed
    // where their gain is low (full-scale speeds found up to 5 % slow, never more than 1 %
    // fast). Where a chair differs from the configuration by more than that, the identified
    // value is nearer the truth.
    let sc = LoadedScenario::load(asset("scenarios/odometry.toml")).unwrap();
    let r = edan_scenario::sweep::Ranges { vary_door: false, plants: true, ..Default::default() };
    let chairs: Vec<_> = (0..3).map(|k| edan_scenario::sweep::Variation::draw(k, 11, &r)).collect();
    let found: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = chairs
            .iter()
            .map(|v| {
                let mut one = sc.clone();
                one.scene.plant = edan_sim::plant::PlantConfig::typical();
                v.apply(&mut one.scene).unwrap();
                let seed = v.seed;
                s.spawn(move || {
                    let truth = one.scene.plant.draw(seed).chair_map(&one.scene.power_module.input_map);
                    (edan_scenario::chair_calibration::calibrate_in_sim(&one, seed).unwrap().0, truth)
                })
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let configured = sc.config.hardware.chair_map;
    for (m, t) in &found {
        println!("identified {m:?}\n     truth {t:?}");
        assert!(m.deadband >= t.deadband - 0.002 && m.deadband <= t.deadband + 0.03, "deadband {} vs {}", m.deadband, t.deadband);
        for (k, a, b) in [
            ("max_forward", m.max_forward, t.max_forward),
            ("max_reverse", m.max_reverse, t.max_reverse),
            ("max_turn", m.max_turn, t.max_turn),
        ] {
            assert!((0.95..=1.01).contains(&(a / b)), "{k} {a} vs {b}");
        }
        assert!((m.shaping_exponent - t.shaping_exponent).abs() <= 0.1, "shaping {} vs {}", m.shaping_exponent, t.shaping_exponent);
        assert!(
            (m.turn_at_max_speed - t.turn_at_max_speed).abs() <= 0.1,
            "turn at speed {} vs {}",
            m.turn_at_max_speed,
            t.turn_at_max_speed
        );
        for (k, a, b, c, tol) in [
            ("deadband", m.deadband, t.deadband, configured.deadband, 0.03),
            ("max_forward", m.max_forward, t.max_forward, configured.max_forward, 0.05 * t.max_forward),
            ("max_reverse", m.max_reverse, t.max_reverse, configured.max_reverse, 0.05 * t.max_reverse),
            ("max_turn", m.max_turn, t.max_turn, configured.max_turn, 0.05 * t.max_turn),
        ] {
            if (c - b).abs() > tol {
                assert!((a - b).abs() < (c - b).abs(), "{k}: identified {a}, configured {c}, truth {b}");
            }
        }
    }
}

#[test]
fn a_sweep_run_records_the_scene_it_ran_in() {
    // A variation of the door and of the robot, written into the scene file's text: the text
    // a recording carries parses back into exactly the scene the run had (the door and the
    // walls where they were moved, the noise, the seed, the plant's ranges and the seed that
    // draws them), not the packaged file it came from.
    let sc = LoadedScenario::load(asset("scenarios/door.toml")).unwrap();
    let r = edan_scenario::sweep::Ranges { plants: true, ..Default::default() };
    for k in [0, 3] {
        let v = edan_scenario::sweep::Variation::draw(k, 1, &r);
        let mut applied = sc.scene.clone();
        v.apply(&mut applied).unwrap();
        let text = v.scene_text(&sc.scene_text, &applied).unwrap();
        let mut back = edan_sim::scene::Scene::parse(&text, "recorded").unwrap();
        back.dir = applied.dir.clone();
        assert_eq!(format!("{back:?}"), format!("{applied:?}"), "{text}");
        assert_ne!(format!("{:?}", sc.scene.door), format!("{:?}", back.door));
        assert_eq!(back.plant.draw(back.sim.seed), applied.plant.draw(applied.sim.seed));
    }
}
