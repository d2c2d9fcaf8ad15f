//! The composed controller's event semantics on the simulated robot: estop and a reported
//! overrun latch the safe state (chair at the analog neutral, arm held where it is) until
//! an explicit reset; requests refused while latched say why; a non-finite arm state never
//! produces a non-finite command.

use edan_hw::{InputFrame, SensorFrame};
use edan_runtime::backend::Backend;
use edan_runtime::*;
use edan_scenario::SimBackend;
use edan_scenario::scenario::LoadedScenario;

fn setup() -> (Controller, SimBackend) {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenarios/manual_drive.toml");
    let sc = LoadedScenario::load(p).unwrap();
    let ctl = sc.controller().unwrap();
    (ctl, SimBackend::new(sc.scene.clone(), 1).unwrap())
}

fn run(ctl: &mut Controller, be: &mut SimBackend, ticks: usize, axes: [f64; 3], ev: &[Event]) {
    let (mut s, mut i) = (SensorFrame::default(), InputFrame::default());
    for k in 0..ticks {
        be.robot.set_input(axes);
        be.read(&mut s, &mut i).unwrap();
        let mut f = EventFrame::default();
        if k == 0 {
            for e in ev {
                f.push(*e);
            }
        }
        let c = *ctl.tick(&s, &i, &f);
        be.write(&c).unwrap();
        be.step();
    }
}

#[test]
fn estop_and_overrun_latch_the_safe_state_until_reset() {
    let neutral = 6.0;
    for latch in [Event::new(EventKind::Estop, 0), Event::new(EventKind::Overrun, 0)] {
        let (mut ctl, mut be) = setup();
        run(&mut ctl, &mut be, 5, [0.0; 3], &[Event::new(EventKind::SetMode, Mode::ManualBase as u8)]);
        run(&mut ctl, &mut be, 1500, [0.7, 0.0, 0.0], &[]);
        assert!(ctl.state.eta[0] > 0.2, "driving");
        assert!((ctl.command.analog.volts[0] - neutral).abs() > 0.1);
        let hand = ctl.state.ee_pose;
        run(&mut ctl, &mut be, 1, [0.7, 0.0, 0.0], &[latch]);
        assert_eq!(ctl.mode(), Mode::Hold);
        assert_eq!(ctl.command.analog.volts, [neutral, neutral], "analog neutral from the tick of the event");
        if latch.kind == EventKind::Overrun as u8 {
            assert_eq!(ctl.state.fault, fault_code::OVERRUN);
        } else {
            assert_eq!(ctl.state.estop, 1);
        }
        // Refused while latched, with the reason; the robot stays stopped with input held.
        let e = ctl.validate(&Event::new(EventKind::SetMode, Mode::WholeBody as u8)).unwrap_err();
        assert!(e.contains("`edan reset`"), "{e}");
        run(&mut ctl, &mut be, 2000, [0.7, 0.0, 0.0], &[Event::new(EventKind::SetMode, Mode::ManualBase as u8)]);
        assert_eq!(ctl.mode(), Mode::Hold, "a mode request while latched is refused by the tick too");
        assert!(be.robot.sim.ground_truth().chair_eta[0].abs() < 0.01, "the chair stopped");
        let drift = ((ctl.state.ee_pose[0] - hand[0]).powi(2) + (ctl.state.ee_pose[2] - hand[2]).powi(2)).sqrt();
        assert!(drift < 0.05, "the arm is held near where it was ({drift} m)");
        // Explicit reset, then driving works again.
        run(&mut ctl, &mut be, 5, [0.0; 3], &[Event::new(EventKind::Reset, 0)]);
        assert_eq!((ctl.state.estop, ctl.state.fault), (0, 0));
        run(&mut ctl, &mut be, 5, [0.0; 3], &[Event::new(EventKind::SetMode, Mode::ManualBase as u8)]);
        run(&mut ctl, &mut be, 1000, [0.7, 0.0, 0.0], &[]);
        assert!(ctl.state.eta[0] > 0.2, "driving again after reset");
    }
}

#[test]
fn a_non_finite_arm_state_never_reaches_the_actuators() {
    let (mut ctl, mut be) = setup();
    run(&mut ctl, &mut be, 100, [0.0; 3], &[]);
    let (mut s, mut i) = (SensorFrame::default(), InputFrame::default());
    be.read(&mut s, &mut i).unwrap();
    s.arm.q[3] = f64::NAN;
    s.arm.tau_sensed[1] = f64::INFINITY;
    let c = *ctl.tick(&s, &i, &EventFrame::default());
    assert!(c.arm.tau.iter().all(|t| t.is_finite()), "{:?}", c.arm.tau);
    assert!(c.analog.volts.iter().all(|v| v.is_finite()));
    assert_eq!(ctl.state.fault, fault_code::NON_FINITE);
    assert_eq!(c.analog.volts, [6.0, 6.0]);
}

/// The hand's steady error after `secs` of a one-state task that holds the hand where it is,
/// on a robot heavier than its URDF (links 10 % heavier, 0.3 kg in the hand), with the gravity
/// trim at `trim_rate`.
fn hold_error_on_a_heavy_robot(trim_rate: f64, secs: f64) -> f64 {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenarios/manual_drive.toml");
    let mut sc = LoadedScenario::load(p).unwrap();
    sc.scene.plant.link_mass_scale = edan_sim::plant::Spread::Value(1.1);
    sc.scene.plant.payload = edan_sim::plant::Spread::Value(0.3);
    sc.config.control.impedance.trim_rate = trim_rate;
    let hold: edan_control::task::TaskSpec = toml::from_str(
        r#"
name = "hold"
initial = "hold"
speed = 0.1
lead_max = 0.05
[drive]
v_max = 0.3
w_max = 0.4
k_position = 0.8
k_heading = 1.5
k_lateral = 1.0
turn_tolerance = 0.03
position_tolerance = 0.015
[door]
hinge_side = "right"
grip_from_hinge = 0.8
grip_standoff = 0.08
grip_fraction = 0.7
lever_radius = 0.012
[[state]]
name = "hold"
fixture = { kind = "hold" }
platform = { kind = "stop" }
hand = "open"
"#,
    )
    .unwrap();
    let mut ctl = sc.controller().unwrap().with_tasks(&[hold]);
    let mut be = SimBackend::new(sc.scene.clone(), 1).unwrap();
    run(&mut ctl, &mut be, 500, [0.0; 3], &[]); // the arm settles in hold
    run(&mut ctl, &mut be, (secs * 1000.0) as usize, [0.0; 3], &[Event::new(EventKind::TaskStart, 1)]);
    let s = &ctl.state;
    assert_eq!(s.mode, Mode::Task as u8, "the task runs");
    (0..3).map(|k| (s.ee_pose[k] - s.ee_target[k]).powi(2)).sum::<f64>().sqrt()
}

#[test]
fn the_gravity_trim_takes_out_the_sag_of_a_robot_heavier_than_its_model() {
    // Without the trim the hand settles where the missing gravity torque balances the
    // impedance: about a centimetre at 800 N/m for 0.3 kg and 10 % heavier links. The trim
    // learns that torque from the observer's residual while the arm is still (2 s time
    // constant) and takes the error to what the joints' friction leaves.
    let untrimmed = hold_error_on_a_heavy_robot(0.0, 8.0);
    let trimmed = hold_error_on_a_heavy_robot(0.5, 8.0);
    println!("hand error held: {:.1} mm untrimmed, {:.1} mm trimmed", untrimmed * 1e3, trimmed * 1e3);
    assert!(untrimmed > 0.004, "the heavy robot sags without the trim: {untrimmed} m");
    assert!(trimmed < 0.3 * untrimmed, "the trim takes most of the sag out: {trimmed} m against {untrimmed} m");
}

#[test]
fn a_task_posture_outside_the_joint_limits_or_of_the_wrong_length_is_refused_by_name() {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenarios/door.toml");
    let sc = LoadedScenario::load(p).unwrap();
    let (urdf, _) = sc.config.read_urdf().unwrap();
    let reach = sc.config.task_specs[0].state.iter().position(|s| s.name == "reach").unwrap();
    for (posture, expect) in [
        (vec![0.1, -1.5, 2.5, 1.0, 0.9, 0.5, -0.7, 1.2], "joint 2 at 2.5 rad is outside its limits"),
        (vec![0.1, -1.5, 1.7], "expected 8 angles"),
    ] {
        let mut c = sc.config.clone();
        c.task_specs[0].state[reach].posture = Some(posture);
        let e = Controller::from_config(&c, &urdf, "edan.urdf").err().expect("refused").to_string();
        assert!(e.contains("edan.urdf") && e.contains("\"reach\"") && e.contains("posture") && e.contains(expect), "{e}");
    }
    // A posture with a non-finite angle is refused where the task is read.
    let mut t = sc.config.task_specs[0].clone();
    t.state[reach].posture = Some(vec![f64::NAN; 8]);
    let e = t.validate().unwrap_err().to_string();
    assert!(e.contains("reach") && e.contains("posture"), "{e}");
    // A wrist roll beyond the last joint's limits (±2.967 rad) is refused the same way; one
    // within them is taken.
    let mut c = sc.config.clone();
    c.task_specs[0].state[reach].wrist_roll = Some(3.1);
    let e = Controller::from_config(&c, &urdf, "edan.urdf").err().expect("refused").to_string();
    assert!(e.contains("\"reach\"") && e.contains("wrist_roll = 3.1") && e.contains("last joint"), "{e}");
    c.task_specs[0].state[reach].wrist_roll = Some(-2.9);
    assert!(Controller::from_config(&c, &urdf, "edan.urdf").is_ok());
    // On an arm whose tool is off its last axis, turning the last joint does not roll the
    // hand in place: refused.
    let tcp = "<origin xyz=\"0 0 0.15\" rpy=\"0 0 0\"/>\n  </joint>\n  <link name=\"tcp\">";
    assert!(urdf.contains(tcp), "the URDF's tcp joint as this test expects it");
    let off = urdf.replace(tcp, &tcp.replace("0 0 0.15", "0.04 0 0.15"));
    let e = Controller::from_config(&c, &off, "off.urdf").err().expect("refused").to_string();
    assert!(e.contains("off.urdf") && e.contains("wrist_roll") && e.contains("last arm joint's axis"), "{e}");
    // (The packaged door task rolls the hand in `tuck` too.)
    for st in c.task_specs.iter_mut().flat_map(|t| t.state.iter_mut()) {
        st.wrist_roll = None;
    }
    assert!(Controller::from_config(&c, &off, "off.urdf").is_ok(), "without a wrist roll that arm is fine");
}
