//! Injected hardware faults (`[[fault]]` in a scenario) end in the safe state with their
//! reason, within a stated number of ticks: the chair stopped (analog neutral and the power
//! module's inhibit line), the arm held where it was in gravity-compensated impedance, the
//! reason in the recorded state, and recovery only on an explicit reset. Task-level faults
//! (camera, door, grasp) end the task in a safe failure state instead.

use edan_runtime::messages::fault_code;
use edan_scenario::scenario::{self, LoadedScenario, RunOutcome};
use std::path::{Path, PathBuf};

fn asset(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets").join(rel)
}

/// The user drives forward in manual-base from 0.5 s; `extra` adds faults, steps, expectations.
fn drive(extra: &str, duration: f64) -> RunOutcome {
    let text = format!(
        r#"name = "fault"
scene = "../scenes/open_floor.toml"
duration = {duration}
[[script]]
at = 0.2
mode = "manual-base"
[[script]]
at = 0.5
axes = [0.5, 0.0, 0.0]
{extra}
"#
    );
    let sc = LoadedScenario::parse(&text, &asset("scenarios/fault.toml")).unwrap();
    scenario::run(&sc, None, None, &mut |_| {}).unwrap()
}

fn m(o: &RunOutcome, k: &str) -> f64 {
    o.metrics[k]
}

fn show(name: &str, o: &RunOutcome) {
    println!(
        "{name}: fault {} at {:.3} s, latency {} ticks, chair moving {:.2} s after, hand drift {:.4} m, final speed {:.3}",
        m(o, "fault"),
        m(o, "fault_first_s"),
        m(o, "fault_latency_ticks"),
        m(o, "stop_after_fault_s"),
        m(o, "hand_drift_after_fault_m"),
        m(o, "final_speed")
    );
}

/// The chair stopped within `stop_s` of the fault, the hand held within 2 cm, the fault latched to the end.
fn assert_safe(name: &str, o: &RunOutcome, code: u8, latency_max: f64, stop_s: f64) {
    show(name, o);
    assert_eq!(m(o, "fault") as u8, code, "{name}: fault code");
    let lat = m(o, "fault_latency_ticks");
    assert!(lat >= 0.0 && lat <= latency_max, "{name}: latched {lat} ticks after the injection (≤ {latency_max})");
    assert!(m(o, "stop_after_fault_s") <= stop_s, "{name}: the chair moved {} s after the fault", m(o, "stop_after_fault_s"));
    assert!(m(o, "final_speed") < 0.02, "{name}: still moving at the end");
    assert!(m(o, "hand_drift_after_fault_m") < 0.02, "{name}: the hand drifted {} m", m(o, "hand_drift_after_fault_m"));
}

#[test]
fn sensor_faults_stop_the_chair_and_hold_the_arm() {
    let f = |kind: &str, more: &str| format!("[[fault]]\nkind = \"{kind}\"\nat = 2.0\n{more}");
    let o = drive(&f("encoder_stuck", "index = 0"), 4.0);
    assert_safe("encoder_stuck", &o, fault_code::STALE, 301.0, 1.5);
    let o = drive(&f("encoder_jump", "index = 1"), 4.0);
    assert_safe("encoder_jump", &o, fault_code::OUT_OF_RANGE, 1.0, 1.5);
    let o = drive(&f("torque_spike", "index = 3\nuntil = 2.005"), 4.0);
    assert_safe("torque_spike", &o, fault_code::OUT_OF_RANGE, 1.0, 1.5);
    let o = drive(&f("torque_nan", "index = 0"), 4.0);
    assert_safe("torque_nan", &o, fault_code::NON_FINITE, 1.0, 1.5);
    let o = drive(&f("sensor_stop", ""), 4.0);
    assert_safe("sensor_stop", &o, fault_code::STALE, 6.0, 1.5);
}

#[test]
fn a_stuck_analog_output_is_caught_by_tracking_and_stopped_by_the_inhibit_line() {
    // Stuck while driving at 0.5; the user lets go at 3 s: the chair keeps going until the
    // tracking check latches (≤ 0.7 s beyond the band), then the inhibit line stops it.
    let o = drive("[[script]]\nat = 3.0\naxes = [0.0, 0.0, 0.0]\n[[fault]]\nkind = \"analog_stuck\"\nat = 2.0\n", 6.0);
    assert_safe("analog_stuck", &o, fault_code::TRACKING, 2000.0, 2.0);
}

#[test]
fn a_latched_fault_holds_until_reset_and_the_chair_drives_again_after_it() {
    // A one-tick torque spike: latched; the spike is long gone but the chair stays stopped
    // until the reset at 4 s, then drives again.
    let o = drive(
        "[[fault]]\nkind = \"torque_spike\"\nat = 2.0\nuntil = 2.001\nindex = 5\n[[script]]\nat = 3.9\naxes = [0.0, 0.0, 0.0]\n[[script]]\nat = 4.0\nevent = \"reset\"\n[[script]]\nat = 4.2\nmode = \"manual-base\"\n[[script]]\nat = 4.3\naxes = [0.5, 0.0, 0.0]\n",
        7.0,
    );
    show("reset", &o);
    assert_eq!(m(&o, "fault"), 0.0, "reset cleared the fault");
    assert!(m(&o, "final_speed") > 0.2, "the chair drives again after the reset");
    assert!((m(&o, "fault_first_s") - 2.0).abs() < 0.002);
}

#[test]
fn head_switch_chatter_is_filtered_and_a_slipping_wheel_is_stopped() {
    // The contact really chatters (in the recorded sensor frames), and no press comes of it.
    let rec = std::env::temp_dir().join(format!("edan-test-{}-bounce.mcap", std::process::id()));
    let text = "name = \"bounce\"\nscene = \"../scenes/open_floor.toml\"\nduration = 3.0\n[[script]]\nat = 0.2\nmode = \"manual-arm\"\n[[fault]]\nkind = \"head_switch_bounce\"\nat = 1.0\nuntil = 2.0\n";
    let sc = LoadedScenario::parse(text, &asset("scenarios/bounce.toml")).unwrap();
    let o = scenario::run(&sc, None, Some(&rec), &mut |_| {}).unwrap();
    show("head_switch_bounce", &o);
    let levels: Vec<u8> = edan_runtime::replay::read(&rec).unwrap().sensor.iter().map(|s| s.head_switch.level).collect();
    std::fs::remove_file(&rec).ok();
    let edges = levels.windows(2).filter(|w| w[0] != w[1]).count();
    assert!(edges > 200, "the injected chatter toggles the contact ({edges} edges)");
    assert_eq!(m(&o, "head_switch_presses"), 0.0, "chatter is no press");
    assert_eq!(m(&o, "fault"), 0.0);
    // A drive wheel on ice: the encoders cannot tell (the wheel turns as commanded), so no
    // fault latches; the slip shows as odometry error, and the chair still stops when the
    // user lets go.
    let o = drive(
        "[[fault]]\nkind = \"wheel_slip\"\nat = 2.0\nindex = 0\n[[script]]\nat = 2.0\naxes = [0.5, 0.5, 0.0]\n[[script]]\nat = 4.5\naxes = [0.0, 0.0, 0.0]\n",
        9.0,
    );
    show("wheel_slip", &o);
    assert_eq!(m(&o, "fault"), 0.0);
    assert!(m(&o, "final_speed") < 0.02, "the chair stops when the user lets go");
    // The slip is real (the same drive without it: a few mm of odometry error).
    assert!(m(&o, "odometry_error_m") > 0.03, "the injected slip shows as odometry error");
    println!("wheel_slip: odometry error {:.3} m, heading error {:.3} rad", m(&o, "odometry_error_m"), m(&o, "heading_error_rad"));
}

/// The packaged door scenario with `extra` appended, run for `duration` s.
fn door(extra: &str, duration: f64) -> RunOutcome {
    let path = asset("scenarios/door.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    let text: String =
        text.lines().map(|l| if l.starts_with("duration = ") { format!("duration = {duration}\n") } else { format!("{l}\n") }).collect();
    assert!(text.contains(&format!("duration = {duration}\n")), "the door scenario sets its duration");
    let sc = LoadedScenario::parse(&format!("{text}\n{extra}"), &path).unwrap();
    scenario::run(&sc, None, None, &mut |_| {}).unwrap()
}

fn states(o: &RunOutcome) -> Vec<&str> {
    o.phases.iter().map(|p| p.2.as_str()).collect()
}

#[test]
fn a_blind_or_lying_camera_ends_the_door_task_before_the_chair_moves() {
    for kind in ["camera_drop", "camera_garbage"] {
        let o = door(&format!("[[fault]]\nkind = \"{kind}\"\nat = 0.0\n"), 6.0);
        println!(
            "{kind}: states {:?}, perception failures {:?}, travel {:.3} m",
            states(&o),
            o.perception_failures,
            m(&o, "chair_travel_m")
        );
        assert_eq!(states(&o), ["detect", "no_door"], "{kind}");
        assert_eq!(m(&o, "task_success"), 0.0);
        assert!(m(&o, "chair_travel_m") < 0.01, "{kind}: the chair moved");
        assert_eq!(m(&o, "fault"), 0.0, "{kind}: a task failure, not a hardware fault");
        if kind == "camera_garbage" {
            assert!(o.perception_failures.0 > 0, "garbage images are rejected by perception");
        }
    }
}

#[test]
fn losing_the_handle_while_opening_stops_the_chair_and_ends_the_task() {
    let o = door("[[fault]]\nkind = \"grasp_lost\"\nat = 30.5\n", 36.5);
    println!(
        "grasp_lost: states {:?}, final speed {:.3}, frame contact {:.1} N, final force {:.2} N, leaf moved {:.3} rad after",
        states(&o),
        m(&o, "final_speed"),
        m(&o, "max_frame_contact_force_n"),
        m(&o, "final_world_force_n"),
        m(&o, "door_moved_after_task_end_rad")
    );
    assert_eq!(states(&o).last(), Some(&"lost"));
    assert_eq!(m(&o, "task_success"), 0.0);
    assert!(m(&o, "final_speed") < 0.02);
    assert_eq!(m(&o, "max_frame_contact_force_n"), 0.0);
    // The lever sprung back and the closer's leaf rest on nothing: the open hand yielded to
    // them (the task's back-off), and the leaf lies in its frame.
    assert!(m(&o, "final_world_force_n") < 2.0, "the robot still presses: {} N", m(&o, "final_world_force_n"));
}

#[test]
fn a_jammed_door_bounds_the_hand_force_and_the_task_gives_up_safely() {
    let o = door("[[fault]]\nkind = \"door_jam\"\nat = 23.0\n", 130.0);
    println!(
        "door_jam: states {:?}, door max {:.2} rad, hand force {:.1} N, leaf contact {:.1} N, frame contact {:.1} N, user distance {:.2} m, fault {}, final force {:.2} N, leaf moved {:.4} rad after",
        o.phases,
        m(&o, "door_angle_max_rad"),
        m(&o, "max_hand_force_n"),
        m(&o, "max_door_contact_force_n"),
        m(&o, "max_frame_contact_force_n"),
        m(&o, "min_arm_user_distance_m"),
        m(&o, "fault"),
        m(&o, "final_world_force_n"),
        m(&o, "door_moved_after_task_end_rad")
    );
    // The user keeps pushing: the seized hinge lets the leaf creep, to `open`'s 0.3 rad after
    // about 30 s of the hand on the handle, then on under the open hand in `push`, but never
    // to where the leaf is clear of the chair (1.55 rad). The hand's force stays at ≈ 45 N
    // (the target leads the hand by at most 5 cm); the chair does not push into the leaf or
    // the frame (the door's contacts are the hand's).
    assert!(m(&o, "door_angle_max_rad") < 1.55);
    assert!(m(&o, "max_hand_force_n") <= 150.0);
    assert!(m(&o, "max_door_contact_force_n") <= 80.0, "the push stays within the states' contact bound");
    assert_eq!(m(&o, "max_body_leaf_force_10ms_n"), 0.0);
    assert_eq!(m(&o, "max_frame_contact_force_n"), 0.0);
    assert_eq!(m(&o, "fault"), 0.0);
    // Then a state's timeout (60 s: `open`'s if the leaf never came ajar, else `push`'s):
    // the task ends in `no_progress`, the hand backs off, the chair stands, nothing is
    // pressed or held at the end.
    let at = |s: &str| o.phases.iter().find(|p| p.2 == s).map(|p| p.0);
    let gave_up = at("no_progress").expect("the task gave up");
    let last = at("push").or(at("open")).unwrap();
    assert_eq!(states(&o).last(), Some(&"no_progress"));
    assert!(gave_up - last <= 60.0 + 0.01, "ended within its bound: {:.2} s in its last state", gave_up - last);
    assert_eq!(m(&o, "task_success"), 0.0);
    assert!(m(&o, "final_speed") < 0.02);
    // Nothing held, nothing pressed, and the leaf no longer moved by the hand: a failure starts
    // the hand's target where the hand is, then yields to the force the arm senses on it (the
    // leaf's and the sprung lever's, 49 N at the giving up) by up to the task's back-off
    // (5 cm). Before the yield, the open hand stayed pressed under the lever at 9-11 N, and
    // the seized leaf crept on 0.02 rad in 10 s under it.
    assert!(m(&o, "final_world_force_n") < 2.0, "the robot still presses: {} N", m(&o, "final_world_force_n"));
    assert!(
        m(&o, "door_moved_after_task_end_rad") < 0.005,
        "the leaf moved {:.4} rad after the task ended",
        m(&o, "door_moved_after_task_end_rad")
    );
}

#[test]
fn braking_from_full_speed_and_turning_in_place_are_no_tracking_faults() {
    // Full forward, then an emergency stop: the chair brakes on its ramp (≈ 0.8 s above the
    // band), converging all the way: no fault besides the stop itself.
    let o = drive("[[script]]\nat = 0.6\naxes = [1.0, 0.0, 0.0]\n[[script]]\nat = 4.0\nevent = \"estop\"\n", 6.0);
    show("full-speed estop", &o);
    assert_eq!(m(&o, "fault"), 0.0);
    assert!(m(&o, "final_speed") < 0.02);
    // Full turn in place, then let go.
    let o = drive(
        "[[script]]\nat = 0.6\naxes = [0.0, 1.0, 0.0]\n[[script]]\nat = 4.0\naxes = [0.0, -1.0, 0.0]\n[[script]]\nat = 7.0\naxes = [0.0, 0.0, 0.0]\n",
        9.0,
    );
    show("turn in place", &o);
    assert_eq!(m(&o, "fault"), 0.0);
    // Creeping forward while turning: near the sine's trough the right wheel stands still for
    // longer than encoder_stuck_ticks while the angular command is large. The stuck check
    // judges each wheel by its own commanded rate (it used to latch STALE encoders here).
    let o = drive("[[sine]]\nfrom = 0.6\nto = 14.0\noffset = [0.2, 0.0, 0.0]\namplitude = [0.05, 0.3, 0.0]\nperiod = 10.47\n", 14.0);
    show("creeping turn", &o);
    assert_eq!(m(&o, "fault"), 0.0);
}

/// A task driven into an obstacle (RELIABILITY.md, contact): a box left on the floor beyond
/// the door, in the chair's path as it drives through. The chair's own body meets it (the
/// arm does not); the chair's check sees it slow while falling behind its command, and the
/// task ends there: the chair stopped, the hand open and backed off, nothing pressed on the
/// box at the end, the reason in the state (`contact_stop` 9), no fault.
#[test]
fn a_box_in_the_chairs_path_ends_the_door_task_with_the_chair_stopped_and_nothing_pressed() {
    let mut sc = LoadedScenario::load(asset("scenarios/door.toml")).unwrap();
    sc.scene.walls.push(edan_sim::scene::WallConfig { center: [3.9, 0.2, 0.2], size: [0.3, 0.5, 0.4], yaw: 0.0 });
    let o = scenario::run(&sc, None, None, &mut |_| {}).unwrap();
    println!(
        "box in the path: stop {} at {:.3} s, {:.3} s after the force passed the bound, force at the stop {:.0} N, peak {:.0} N, final {:.2} N, final speed {:.3}, fault {}, states {:?}",
        m(&o, "contact_stop_joint"),
        m(&o, "contact_stop_time_s"),
        m(&o, "contact_stop_latency_s"),
        m(&o, "contact_stop_force_n"),
        m(&o, "max_frame_contact_force_n"),
        m(&o, "final_world_force_n"),
        m(&o, "final_speed"),
        m(&o, "fault"),
        states(&o)
    );
    assert_eq!(m(&o, "contact_stop_joint"), edan_runtime::messages::CONTACT_STOP_CHAIR as f64, "the chair's check stopped it");
    // Its 50 ms window and 3 ticks of persistence after the force passed the bound; the
    // tracking fault would have taken 1.6 s.
    assert!(m(&o, "contact_stop_latency_s") <= 0.1);
    assert_eq!(m(&o, "task_success"), 0.0);
    assert_eq!(m(&o, "fault"), 0.0);
    assert!(m(&o, "final_speed") < 0.02, "the chair stands");
    assert!(m(&o, "final_world_force_n") <= 2.0, "nothing pressed on the box or held at the end");
}
