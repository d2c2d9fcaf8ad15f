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
