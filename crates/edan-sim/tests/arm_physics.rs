//! The simulated arm against physics: model gravity torques hold it still; a conservative
//! swing keeps its energy at the scenes' step; impacts on the joint limits never add energy
//! and no joint passes its limit.

use edan_model::{Data, crba, gravity};
use edan_sim::arm_bench::ArmBench;

const Q0: [f64; 8] = [0.3, 0.4, -0.2, 0.9, 0.1, -0.7, 0.5, 0.2];

#[test]
fn model_gravity_torques_hold_the_simulated_arm_still() {
    let mut b = ArmBench::new(&Q0, 1e-3).unwrap();
    let model = b.robot.model.clone();
    let mut data = Data::new(&model);
    let mut worst: f64 = 0.0;
    for _ in 0..2000 {
        let (q, _) = b.state();
        let g = gravity(&model, &mut data, &q).clone();
        b.step(g.as_slice());
        let (q, _) = b.state();
        for k in 0..8 {
            worst = worst.max((q[k] - Q0[k]).abs());
        }
    }
    println!("max joint drift over 2 s under model gravity compensation: {worst:.3e} rad");
    assert!(worst < 1e-4, "arm drifted {worst:e} rad under model gravity torques");
    // And without compensation it falls: the test can fail.
    let mut b = ArmBench::new(&Q0, 1e-3).unwrap();
    for _ in 0..200 {
        b.step(&[0.0; 8]);
    }
    let (q, _) = b.state();
    let fell = q.iter().zip(Q0).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(fell > 1e-2, "an uncompensated arm should move ({fell})");
}

fn potential(model: &edan_model::Model, data: &mut Data, q: &[f64]) -> f64 {
    edan_model::forward_kinematics(model, data, q);
    (1..model.joints.len()).map(|i| -model.gravity.dot(&model.inertias[i].transformed(&data.o_mi[i]).h)).sum()
}

fn kinetic(model: &edan_model::Model, data: &mut Data, q: &[f64], v: &[f64]) -> f64 {
    let m = crba(model, data, q).clone();
    let vv = nalgebra::DVector::from_column_slice(v);
    0.5 * vv.dot(&(&m * &vv))
}

/// Joint springs (N·m/rad) about `Q0`, stiff enough that every joint swings at a few Hz.
const K_SPRING: [f64; 8] = [400.0, 400.0, 200.0, 200.0, 100.0, 60.0, 40.0, 20.0];

#[test]
fn a_conservative_swing_keeps_its_energy_at_the_scenes_step() {
    // Gravity compensated by edan-model (a torque command held over each step, as a
    // controller applies it) and a conservative spring on every joint (a plant element): the
    // total energy ½ q̇ᵀMq̇ + ½ Σ k (q − q0)² is a constant of the motion. Released from 0.3 rad
    // off its springs' rest, at the scenes' 1 ms step, over 10 s.
    let dt = 1e-3;
    let q_start: Vec<f64> = Q0.iter().enumerate().map(|(k, q)| q + if k % 2 == 0 { 0.3 } else { -0.3 }).collect();
    let mut b = ArmBench::new(&q_start, dt).unwrap();
    // Gravity compensated exactly and continuously (the ideal compensator: the plant's
    // gravity removed), so that what is measured is the integrator, not the hold of a
    // torque command over a step.
    b.robot.dynamics.model.gravity = nalgebra::Vector3::zeros();
    b.robot.dynamics.spring.copy_from_slice(&K_SPRING);
    b.robot.dynamics.spring_rest.copy_from_slice(&Q0);
    let model = b.robot.model.clone();
    let mut data = Data::new(&model);
    let energy = |data: &mut Data, q: &[f64], v: &[f64]| {
        kinetic(&model, data, q, v) + (0..8).map(|k| 0.5 * K_SPRING[k] * (q[k] - Q0[k]).powi(2)).sum::<f64>()
    };
    let (q, v) = b.state();
    let e0 = energy(&mut data, &q, &v);
    let (mut worst, mut kmax) = (0.0f64, 0.0f64);
    let tau = [0.0; 8];
    for _ in 0..(10.0 / dt).round() as usize {
        b.step(&tau);
        let (q, v) = b.state();
        worst = worst.max((energy(&mut data, &q, &v) - e0).abs());
        assert!(b.robot.dynamics.constraint_tau.iter().all(|t| *t == 0.0), "the swing should stay inside the joint limits: {q:?}");
        kmax = kmax.max(kinetic(&model, &mut data, &q, &v));
    }
    println!(
        "conservative swing, 10 s at 1 ms: energy {e0:.2} J, worst deviation {worst:.4} J ({:.3} %), peak kinetic {kmax:.1} J",
        100.0 * worst / e0
    );
    assert!(kmax > 0.3 * e0, "the arm should swing (peak kinetic {kmax} J of {e0} J)");
    assert!(worst < 0.005 * e0, "energy drifted by {worst} J of {e0} J");
}

/// The unforced, frictionless arm dropped from `q_start` for `secs`: (largest energy gain,
/// peak kinetic energy, joint-limit contact seen).
fn drop_swing(q_start: &[f64], secs: f64) -> (f64, f64, bool) {
    let dt = 1e-3;
    let mut b = ArmBench::new(q_start, dt).unwrap();
    let model = b.robot.model.clone();
    let mut data = Data::new(&model);
    let (q, v) = b.state();
    let e0 = kinetic(&model, &mut data, &q, &v) + potential(&model, &mut data, &q);
    let (mut gain, mut kmax, mut at_limit) = (0.0f64, 0.0f64, false);
    for _ in 0..(secs / dt).round() as usize {
        b.step(&[0.0; 8]);
        let (q, v) = b.state();
        let e = kinetic(&model, &mut data, &q, &v) + potential(&model, &mut data, &q);
        gain = gain.max(e - e0);
        kmax = kmax.max(kinetic(&model, &mut data, &q, &v));
        at_limit |= b.robot.dynamics.constraint_tau.iter().any(|t| *t != 0.0);
        for k in 0..8 {
            let j = &model.joints[k + 1];
            assert!(q[k] >= j.lower - 1e-9 && q[k] <= j.upper + 1e-9, "joint {k} at {} passed its limits [{}, {}]", q[k], j.lower, j.upper);
        }
    }
    (gain, kmax, at_limit)
}

#[test]
fn joint_limit_impacts_never_gain_energy_and_hold_the_limits() {
    // Dropped without torque, the arm falls onto its joint limits again and again: each
    // impact is perfectly inelastic at the limit (energy may only be lost), and no joint
    // passes its limit.
    let (gain, kmax, at_limit) = drop_swing(&Q0, 3.0);
    println!("unforced drop onto the limits, 3 s: energy gain {gain:.2e} J, peak kinetic {kmax:.1} J");
    assert!(at_limit, "the drop should reach a joint limit");
    assert!(kmax > 20.0, "the arm should fall");
    assert!(gain < 1e-6 * kmax.max(1.0), "a limit impact injected {gain} J");
}
