//! The QP safety filter (clarabel) and the supervisor: each limit, the user-distance
//! barrier and each fault class triggers, and what reaches the actuators stays within
//! limits and finite.

mod common;

use edan_control::*;

fn filter() -> SafetyFilter {
    SafetyFilter::new(SafetyConfig { eta_max: [0.8, 1.0], accel_max: [1.0, 2.0], user_distance_min: 0.3, gamma: 1.2 }).unwrap()
}

#[test]
fn commands_inside_the_limits_pass_unchanged() {
    let mut f = filter();
    let (eta, o) = f.filter([0.3, -0.2], [0.3, -0.2], [0.9, -0.4], [-0.2, 0.0], false, 1e-3);
    assert_eq!(o, FilterOutcome::Unchanged);
    assert!((eta[0] - 0.3).abs() < 1e-6 && (eta[1] + 0.2).abs() < 1e-6, "{eta:?}");
}

#[test]
fn velocity_and_acceleration_limits_hold() {
    let mut f = filter();
    // Far beyond the velocity limit, starting at it: clipped to the limit.
    let (eta, o) = f.filter([3.0, -5.0], [0.8, -1.0], [0.9, -0.4], [-0.2, 0.0], false, 1e-3);
    assert_eq!(o, FilterOutcome::Modified);
    assert!(eta[0] <= 0.8 + 1e-6 && eta[1] >= -1.0 - 1e-6);
    assert!((eta[0] - 0.8).abs() < 1e-4 && (eta[1] + 1.0).abs() < 1e-4, "{eta:?}");
    // A jump from rest: limited to accel·dt per tick.
    let (eta, _) = f.filter([0.5, 0.5], [0.0, 0.0], [0.9, -0.4], [-0.2, 0.0], false, 0.01);
    assert!((eta[0] - 0.01).abs() < 1e-4 && (eta[1] - 0.02).abs() < 1e-4, "{eta:?}");
}

#[test]
fn the_closed_form_equals_the_clarabel_solution() {
    // Oracle: the same QP solved by clarabel (always_solve) on random commands, previous
    // commands and hand positions, held or not.
    let (mut fast, mut qp) = (filter(), filter());
    qp.always_solve = true;
    let mut seed = 12345u64;
    let mut rnd = |a: f64, b: f64| {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        a + (b - a) * ((seed >> 11) as f64 / (1u64 << 53) as f64)
    };
    let (mut modified, mut solved) = (0, 0);
    for _ in 0..2000 {
        let eta_d = [rnd(-1.5, 1.5), rnd(-2.0, 2.0)];
        let prev = [rnd(-0.8, 0.8), rnd(-1.0, 1.0)];
        let hand = [rnd(0.0, 0.9), rnd(-0.6, 0.2)];
        let held = rnd(0.0, 1.0) < 0.5;
        let dt = rnd(1e-3, 0.05);
        let (a, oa) = fast.filter(eta_d, prev, hand, [-0.2, 0.0], held, dt);
        let (b, ob) = qp.filter(eta_d, prev, hand, [-0.2, 0.0], held, dt);
        if ob == FilterOutcome::Failed {
            continue;
        }
        solved += 1;
        modified += (oa == FilterOutcome::Modified) as usize;
        assert!((a[0] - b[0]).abs() < 1e-6 && (a[1] - b[1]).abs() < 1e-6, "{eta_d:?} {prev:?} {hand:?} {held}: {a:?} vs {b:?}");
    }
    assert!(solved > 1500 && modified > 500, "{solved} solved, {modified} modified");
}

#[test]
fn the_chair_stops_before_the_held_hand_comes_closer_to_the_user_than_the_threshold() {
    // Passing through the door: the hand is held on the door, the chair drives forward,
    // so the user approaches the hand. Simulate the closed loop of the filter alone.
    let mut f = filter();
    let p_user = [-0.2, 0.0];
    let mut hand_in_c = [0.6, -0.2];
    let mut eta_prev = [0.0, 0.0];
    let dt = 1e-3;
    let mut min_d: f64 = f64::INFINITY;
    let mut modified = 0;
    for _ in 0..8000 {
        let (eta, o) = f.filter([0.4, 0.0], eta_prev, hand_in_c, p_user, true, dt);
        if o == FilterOutcome::Modified {
            modified += 1;
        }
        assert!(eta.iter().all(|x| x.is_finite()) && eta[0] <= 0.8 + 1e-6);
        // The hand is fixed in the world: in C it moves back as the chair moves forward.
        // ṗ = −v x̂ − ω ẑ × p
        let (px, py) = (hand_in_c[0], hand_in_c[1]);
        hand_in_c[0] += (-eta[0] + eta[1] * py) * dt;
        hand_in_c[1] += (-eta[1] * px) * dt;
        eta_prev = eta;
        min_d = min_d.min((hand_in_c[0] - p_user[0]).hypot(hand_in_c[1] - p_user[1]));
    }
    println!("closest approach {min_d:.4} m (threshold 0.3 m), final forward speed {:.4} m/s, {modified} ticks modified", eta_prev[0]);
    assert!(min_d >= 0.3 - 1e-3, "the hand came to {min_d} m of the user");
    assert!(eta_prev[0].abs() < 0.01, "the chair stopped");
    assert!(modified > 0);
    // Driving backwards (away from the hand) is still allowed at the threshold.
    let (eta, _) = f.filter([-0.3, 0.0], [0.0, 0.0], [0.1, 0.0], p_user, true, 0.5);
    assert!(eta[0] < -0.2, "reverse stays allowed: {eta:?}");
}

#[test]
fn non_finite_inputs_give_a_stop_never_a_nan() {
    let mut f = filter();
    let (eta, o) = f.filter([f64::NAN, 0.0], [0.0, 0.0], [0.9, -0.4], [-0.2, 0.0], true, 1e-3);
    assert_eq!(o, FilterOutcome::Failed);
    assert_eq!(eta, [0.0, 0.0]);
}

fn sup() -> Supervisor {
    Supervisor::new(common::packaged().supervisor)
}

#[test]
fn each_fault_class_latches_the_safe_state_with_its_reason_until_reset() {
    let ok = [0.1; 8];
    let cases: [(&str, Box<dyn Fn(&mut [f64; 8], &mut [f64; 8], &mut [f64; 8], &mut u64, &mut [f64; 8], &mut [f64; 2])>, FaultReason); 7] = [
        ("NaN joint angle", Box::new(|q, _, _, _, _, _| q[3] = f64::NAN), FaultReason::NonFinite(Source::ArmState)),
        ("joint too fast", Box::new(|_, dq, _, _, _, _| dq[5] = 9.0), FaultReason::OutOfRange(Source::ArmState)),
        ("NaN torque sensor", Box::new(|_, _, ts, _, _, _| ts[0] = f64::NAN), FaultReason::NonFinite(Source::TorqueSensors)),
        ("torque sensor spike", Box::new(|_, _, ts, _, _, _| ts[2] = 900.0), FaultReason::OutOfRange(Source::TorqueSensors)),
        ("stale input", Box::new(|_, _, _, last, _, _| *last = 0), FaultReason::Stale(Source::Input)),
        ("torque over the limit", Box::new(|_, _, _, _, tc, _| tc[6] = 50.0), FaultReason::TorqueLimit),
        ("NaN platform command", Box::new(|_, _, _, _, _, e| e[0] = f64::NAN), FaultReason::NonFinite(Source::Command)),
    ];
    for (name, inject, reason) in cases {
        let mut s = sup();
        let (mut q, mut dq, mut ts, mut last, mut tc, mut eta) = (ok, ok, ok, 1000u64, ok, [0.1, 0.0]);
        assert!(s.check(1000, &q, &dq, &ts, last, &tc, &eta), "{name}: clean tick passes");
        inject(&mut q, &mut dq, &mut ts, &mut last, &mut tc, &mut eta);
        assert!(!s.check(1001, &q, &dq, &ts, last, &tc, &eta), "{name}: must trip");
        assert_eq!(s.fault, Some(reason), "{name}");
        // Latched: clean data does not clear it, only reset does.
        assert!(!s.check(1002, &ok, &ok, &ok, 1002, &ok, &[0.0, 0.0]), "{name}: latched");
        s.reset();
        assert!(s.check(1003, &ok, &ok, &ok, 1003, &ok, &[0.0, 0.0]), "{name}: recovers on reset");
    }
    let mut s = sup();
    s.qp_failed(5);
    assert_eq!(s.fault, Some(FaultReason::QpFailed));
}

#[test]
fn a_wheel_counts_as_stuck_only_when_its_own_command_turns_it() {
    // Creeping forward while turning (0.045 m/s, −0.18 rad/s): the right wheel's commanded
    // rate is ≈ 0, so its count may stand still for as long as the manoeuvre lasts; the left
    // wheel is commanded and does turn. Found by a gain search whose slow runs latched
    // STALE(encoders) when any axis of the analog command was large.
    let mut s = sup();
    let n = s.cfg.encoder_stuck_ticks + 50;
    let params = edan_model::platform::PlatformParams::from_model(&common::arm()).unwrap();
    let eta_cmd = [0.045, -0.18];
    let w = params.wheel_rates_from_eta(&nalgebra::Vector2::new(eta_cmd[0], eta_cmd[1]));
    let wheel_cmd = [w[0], w[1]];
    assert!(wheel_cmd[0].abs() < s.cfg.moving_wheel_rate && wheel_cmd[1].abs() > s.cfg.moving_wheel_rate, "{wheel_cmd:?}");
    let pc = PlatformCheck {
        wheel_rates: [0.0, wheel_cmd[1]],
        counts_changed: [false, true],
        wheel_cmd_prev: wheel_cmd,
        eta: eta_cmd,
        eta_cmd_prev: eta_cmd,
    };
    for t in 0..n {
        assert!(s.check_platform(t, &pc), "tick {t}: {:?}", s.fault);
    }
    // The same frozen count on the wheel that is commanded to turn is a stuck encoder.
    let frozen = PlatformCheck { counts_changed: [true, false], ..pc };
    let tripped = (0..n).find(|&t| !s.check_platform(n + t, &frozen));
    assert_eq!(tripped, Some(s.cfg.encoder_stuck_ticks), "latches after encoder_stuck_ticks");
    assert_eq!(s.fault, Some(FaultReason::Stale(Source::Encoders)));
}
