//! The momentum observer against a known external torque on the simulated arm, and the
//! following-mode mapping of Eq. (24) against a known force on the simulated hand.

use edan_control::{FollowingMap, MomentumObserver};
use edan_model::{Data, Model, compute_all_terms, edan, gravity};
use edan_sim::arm_bench::ArmBench;

fn arm() -> Model {
    Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::arm_options()).unwrap()
}

#[test]
fn observer_converges_to_a_known_external_torque_with_its_time_constant() {
    // The simulated arm gets g(q) + τ_ext; the observer is told only g(q), so τ_ext is
    // external to it. Its estimate must follow τ_ext (1 − e^{−K_O t}).
    let model = arm();
    let q0 = [0.1, 0.5, 0.2, -1.3, 0.3, 0.9, -0.2, 0.4];
    let mut b = ArmBench::new(&q0, 1e-3).unwrap();
    let mut d = Data::new(&model);
    let k_o = 50.0;
    let mut obs = MomentumObserver::new(&model, k_o);
    let tau_ext = [0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0];
    let mut at_tau = None;
    for k in 1..=120 {
        let (q, v) = b.state();
        let g = gravity(&model, &mut d, &q).clone();
        let applied: Vec<f64> = (0..8).map(|i| g[i] + tau_ext[i]).collect();
        obs.update(&model, &q, &v, g.as_slice(), 1e-3);
        b.step(&applied);
        if k == 20 {
            at_tau = Some(obs.r.clone());
        }
    }
    let r20 = at_tau.unwrap();
    let expect = 2.0 * (1.0 - (-k_o * 0.020f64).exp());
    println!("after 1/K_O = 20 ms: estimate {:.3} N·m (first-order: {expect:.3}); after 120 ms: {:.3}", r20[3], obs.r[3]);
    assert!((r20[3] - expect).abs() < 0.15, "time constant: {} vs {expect}", r20[3]);
    assert!((obs.r[3] - 2.0).abs() < 0.1, "converged to {}", obs.r[3]);
    // The other joints see only what the simulator's integration dissipates as the arm
    // speeds up (a phantom "external" torque; Rapier's semi-implicit multibody step).
    let phantom = [0usize, 1, 2, 4, 5, 6, 7].iter().map(|&i| obs.r[i].abs()).fold(0.0, f64::max);
    println!("largest estimate on the other joints: {phantom:.3} N·m");
    assert!(phantom < 0.25, "phantom external torque {phantom} N·m");
}

#[test]
fn the_observer_on_terms_computed_elsewhere_is_the_observer() {
    // The controller hands the observer the impedance's M, C and g at the same (q, q̇): the
    // residuals must be the ones the observer computes itself, bit for bit.
    let model = arm();
    let q0 = [0.1, 0.5, 0.2, -1.3, 0.3, 0.9, -0.2, 0.4];
    let mut b = ArmBench::new(&q0, 1e-3).unwrap();
    let mut d = Data::new(&model);
    let (mut own, mut shared) = (MomentumObserver::new(&model, 40.0), MomentumObserver::new(&model, 40.0));
    own.fast_gain = 200.0;
    shared.fast_gain = 200.0;
    for k in 0..200 {
        let (q, v) = b.state();
        let tau: Vec<f64> = (0..8).map(|i| 0.5 * ((k + i) as f64 * 0.1).sin()).collect();
        own.update(&model, &q, &v, &tau, 1e-3);
        compute_all_terms(&model, &mut d, &q, &v);
        shared.update_with_terms(&d, &q, &v, &tau, 1e-3);
        assert_eq!(own.r.as_slice(), shared.r.as_slice(), "tick {k}");
        assert_eq!(own.r_fast.as_slice(), shared.r_fast.as_slice(), "tick {k}");
        b.step(&tau);
    }
    assert!(own.r.iter().any(|r| r.abs() > 1e-3), "the residuals moved");
}

#[test]
fn following_map_recovers_a_push_on_the_hand_as_a_forward_force() {
    // A pure end-effector force f, expressed as joint torques Jᵀ f, maps back to f.
    let model = arm();
    let q = [0.1, 0.5, 0.2, -1.3, 0.3, 0.9, -0.2, 0.4];
    let ee = model.frame_id(edan::FRAME_EE).unwrap();
    let mut map = FollowingMap::new(&model, ee, 1e-4);
    let mut d = Data::new(&model);
    edan_model::forward_kinematics(&model, &mut d, &q);
    let p = edan_model::update_frame_placement(&model, &mut d, ee).trans;
    let mut j = nalgebra::Matrix6xX::zeros(8);
    edan_model::compute_frame_jacobian(&model, &mut d, ee, edan_model::ReferenceFrame::LocalWorldAligned, &mut j);
    let f = nalgebra::Vector6::new(15.0, -4.0, 2.0, 0.0, 0.0, 0.0);
    let tau = j.transpose() * f;
    let (tb, w) = map.platform_wrench(&model, &q, &tau);
    assert!((w - f).amax() < 1e-3, "wrench {w:?}");
    assert!((tb[0] - 15.0).abs() < 1e-3, "forward force {}", tb[0]);
    let nz = p.x * f[1] - p.y * f[0];
    assert!((tb[1] - nz).abs() < 1e-3, "yaw torque {} vs {nz}", tb[1]);
}
