//! The simulated arm against physics and against edan-model: model gravity torques hold it
//! still; with zero torque and no friction it swings with its energy conserved.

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

fn energy(model: &edan_model::Model, data: &mut Data, q: &[f64], v: &[f64]) -> f64 {
    let m = crba(model, data, q).clone();
    let vv = nalgebra::DVector::from_column_slice(v);
    let kin = 0.5 * vv.dot(&(&m * &vv));
    edan_model::forward_kinematics(model, data, q);
    let pot: f64 = (1..model.joints.len()).map(|i| -model.gravity.dot(&model.inertias[i].transformed(&data.o_mi[i]).h)).sum();
    kin + pot
}

/// Swing the unforced, frictionless arm for 2 s at step `dt`; returns (largest energy gain,
/// largest energy loss, peak kinetic energy), energy from edan-model's M and potential.
fn swing(dt: f64) -> (f64, f64, f64) {
    swing_with(dt, 4)
}

fn swing_with(dt: f64, substeps: usize) -> (f64, f64, f64) {
    let mut b = ArmBench::with_substeps(&Q0, dt, substeps).unwrap();
    let model = b.robot.model.clone();
    let mut data = Data::new(&model);
    let (q, v) = b.state();
    let e0 = energy(&model, &mut data, &q, &v);
    let (mut gain, mut loss, mut kmax) = (0.0f64, 0.0f64, 0.0f64);
    for _ in 0..(2.0 / dt).round() as usize {
        b.step(&[0.0; 8]);
        let (q, v) = b.state();
        let e = energy(&model, &mut data, &q, &v);
        gain = gain.max(e - e0);
        loss = loss.max(e0 - e);
        let m = crba(&model, &mut data, &q).clone();
        let vv = nalgebra::DVector::from_column_slice(&v);
        kmax = kmax.max(0.5 * vv.dot(&(&m * &vv)));
    }
    (gain, loss, kmax)
}

#[test]
fn unforced_frictionless_arm_conserves_energy_within_the_integrators_dissipation() {
    // Rapier integrates multibodies semi-implicitly (implicit Coriolis terms), which is
    // dissipative: energy may only decrease, and less so as the step shrinks. Stated
    // tolerance for a 2 s free swing from Q0 (peak kinetic energy ≈ 180 J): gain < 0.5 % and
    // loss < 25 % of the peak kinetic energy at 1 ms; the loss at 0.5 ms under half of it.
    let (gain, loss, kmax) = swing(1e-3);
    let (_, loss_half, _) = swing(5e-4);
    println!("1 ms: gain {gain:.3} J, loss {loss:.2} J of peak kinetic {kmax:.1} J; 0.5 ms: loss {loss_half:.2} J");
    assert!(kmax > 50.0, "the arm should swing");
    assert!(gain < 0.005 * kmax, "the simulator injected {gain} J");
    assert!(loss < 0.25 * kmax, "energy lost {loss} J of {kmax} J");
    assert!(loss_half < 0.5 * loss, "dissipation should shrink with the step: {loss_half} vs {loss}");
}

#[test]
fn dissipation_per_solver_substep_setting_is_reported() {
    // The scenes run 1 substep (3× faster); this records what that costs in energy.
    for n in [1usize, 2, 4] {
        let (gain, loss, kmax) = swing_with(1e-3, n);
        println!(
            "{n} substep(s) at 1 ms: energy gain {gain:.3} J, loss {loss:.1} J of peak kinetic {kmax:.1} J ({:.0} %)",
            100.0 * loss / kmax
        );
        assert!(gain < 0.005 * kmax, "{n} substeps injected {gain} J");
    }
}
