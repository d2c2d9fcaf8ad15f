//! The whole-body arm law of Eq. (18), Eq. (19), Eq. (20): the null-space torque produces no end-effector
//! acceleration, the impedance is passive, and on the simulated robot the arm holds a pose
//! against gravity and a push with the stiffness it was given.

use edan_control::{ImpedanceConfig, ImpedanceTarget, WholeBodyImpedance};
use edan_model::{Data, Model, edan, forward_kinematics, update_frame_placement};
use nalgebra::{DMatrix, DVector};

fn arm() -> Model {
    Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::arm_options()).unwrap()
}

fn cfg() -> ImpedanceConfig {
    ImpedanceConfig::paper(500.0, 40.0, 0.8, 100.0, 20.0)
}

fn target_at(model: &Model, q: &[f64], offset: [f64; 3]) -> ImpedanceTarget {
    let mut d = Data::new(model);
    forward_kinematics(model, &mut d, q);
    let mut x = update_frame_placement(model, &mut d, model.frame_id(edan::FRAME_EE).unwrap());
    x.trans += nalgebra::Vector3::new(offset[0], offset[1], offset[2]);
    let pe = update_frame_placement(model, &mut d, model.frame_id(edan::FRAME_ELBOW).unwrap()).trans;
    ImpedanceTarget { x_ee_d: x, p_elbow_d: pe + nalgebra::Vector3::new(0.0, 0.1, 0.0) }
}

const Q: [f64; 8] = [0.1, 0.5, 0.2, -1.3, 0.3, 0.9, -0.2, 0.4];

#[test]
fn null_space_torque_produces_no_end_effector_acceleration() {
    let model = arm();
    let mut law =
        WholeBodyImpedance::new(&model, cfg(), model.frame_id(edan::FRAME_EE).unwrap(), model.frame_id(edan::FRAME_ELBOW).unwrap());
    let t = target_at(&model, &Q, [0.05, -0.03, 0.02]);
    assert!(law.update(&model, &Q, &[0.1, -0.2, 0.3, 0.0, 0.1, -0.1, 0.2, 0.0], &t));
    let jminv = DMatrix::from_column_slice(6, 8, law.jacobian().as_slice()) * law.minv();
    let acc = &jminv * &law.out.tau_null;
    let scale = (&jminv * &law.out.tau_imp).amax();
    println!("|J M⁻¹ τ_null| = {:.2e} (|J M⁻¹ τ_imp| = {scale:.2e})", acc.amax());
    assert!(law.out.tau_null.amax() > 1e-3, "the elbow task should act");
    assert!(acc.amax() < 1e-9 * scale.max(1.0));
}

#[test]
fn a_posture_acts_in_the_null_space_only_and_its_reference_moves_at_the_posture_rate() {
    let model = arm();
    let mut c = cfg();
    (c.k_posture, c.d_posture, c.posture_rate) = (20.0, 2.0, 0.2);
    let mut law = WholeBodyImpedance::new(&model, c, model.frame_id(edan::FRAME_EE).unwrap(), model.frame_id(edan::FRAME_ELBOW).unwrap());
    let t = target_at(&model, &Q, [0.05, -0.03, 0.02]);
    let v = [0.1, -0.2, 0.3, 0.0, 0.1, -0.1, 0.2, 0.0];
    assert!(law.update(&model, &Q, &v, &t));
    let without = law.out.tau_null.clone();
    // The reference starts at the measured posture and moves at most rate·dt per joint.
    let goal = [0.4, 0.0, 0.9, -0.3, 0.3, 0.2, 0.5, 0.4];
    let dt = 0.001;
    law.set_posture(Some(&goal), &Q, dt);
    let p = law.posture().unwrap().to_vec();
    for k in 0..8 {
        let expected = Q[k] + (goal[k] - Q[k]).clamp(-0.2 * dt, 0.2 * dt);
        assert!((p[k] - expected).abs() < 1e-15, "joint {k}: {} against {expected}", p[k]);
    }
    for _ in 0..10_000 {
        law.set_posture(Some(&goal), &Q, dt); // 10 s: every joint is within 2 rad of its goal
    }
    assert_eq!(law.posture().unwrap(), &goal[..]);
    assert!(law.update(&model, &Q, &v, &t));
    let jminv = DMatrix::from_column_slice(6, 8, law.jacobian().as_slice()) * law.minv();
    let acc = &jminv * &law.out.tau_null;
    let scale = (&jminv * &law.out.tau_imp).amax();
    let change = (&law.out.tau_null - &without).amax();
    println!("posture torque {change:.2} N·m; |J M⁻¹ τ_null| = {:.2e} (|J M⁻¹ τ_imp| = {scale:.2e})", acc.amax());
    assert!(change > 1.0, "the posture task acts: {change} N·m");
    assert!(acc.amax() < 1e-9 * scale.max(1.0), "and moves the hand not at all");
    // Cleared (and a goal of another length, or not finite, clears it too).
    law.set_posture(Some(&goal[..7]), &Q, dt);
    assert!(law.posture().is_none());
    law.set_posture(Some(&goal), &Q, dt);
    law.set_posture(Some(&[f64::NAN; 8]), &Q, dt);
    assert!(law.posture().is_none());
    assert!(law.update(&model, &Q, &v, &t));
    assert!((&law.out.tau_null - &without).amax() < 1e-12, "no posture: the elbow task alone");
}

#[test]
fn impedance_energy_never_increases_without_input() {
    // Closed loop with edan-model's own dynamics as the plant (gravity compensated):
    // M q̈ + C q̇ = τ_imp; total energy ½ q̇ᵀ M q̇ + V must not increase (RK4, 0.5 ms).
    let model = arm();
    let mut c = cfg();
    c.k_elbow = 0.0;
    c.d_elbow = 0.0;
    let ee = model.frame_id(edan::FRAME_EE).unwrap();
    let el = model.frame_id(edan::FRAME_ELBOW).unwrap();
    let mut law = WholeBodyImpedance::new(&model, c, ee, el);
    let t = target_at(&model, &Q, [0.08, 0.05, -0.06]);
    let mut d = Data::new(&model);
    let accel = |law: &mut WholeBodyImpedance, d: &mut Data, q: &[f64], v: &[f64]| -> (Vec<f64>, f64) {
        law.update(&model, q, v, &t);
        edan_model::compute_all_terms(&model, d, q, v);
        let rhs = &law.out.tau_imp - (&d.c * DVector::from_column_slice(v));
        let a = d.m.clone().cholesky().unwrap().solve(&rhs);
        let vv = DVector::from_column_slice(v);
        let e = 0.5 * vv.dot(&(&d.m * &vv)) + law.out.potential;
        (a.as_slice().to_vec(), e)
    };
    let (mut q, mut v) = (Q.to_vec(), vec![0.0; 8]);
    let (_, mut e_prev) = accel(&mut law, &mut d, &q, &v);
    let e0 = e_prev;
    let h = 5e-4;
    for _ in 0..4000 {
        let (k1, _) = accel(&mut law, &mut d, &q, &v);
        let add = |x: &[f64], y: &[f64], s: f64| x.iter().zip(y).map(|(a, b)| a + s * b).collect::<Vec<_>>();
        let (q2, v2) = (add(&q, &v, 0.5 * h), add(&v, &k1, 0.5 * h));
        let (k2, _) = accel(&mut law, &mut d, &q2, &v2);
        let (q3, v3) = (add(&q, &v2, 0.5 * h), add(&v, &k2, 0.5 * h));
        let (k3, _) = accel(&mut law, &mut d, &q3, &v3);
        let (q4, v4) = (add(&q, &v3, h), add(&v, &k3, h));
        let (k4, _) = accel(&mut law, &mut d, &q4, &v4);
        for i in 0..8 {
            q[i] += h / 6.0 * (v[i] + 2.0 * v2[i] + 2.0 * v3[i] + v4[i]);
            v[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
        let (_, e) = accel(&mut law, &mut d, &q, &v);
        assert!(e <= e_prev + 1e-9 * e0, "energy rose from {e_prev} to {e}");
        e_prev = e;
    }
    println!("energy {e0:.4} J -> {e_prev:.4} J over 2 s");
    assert!(e_prev < 0.2 * e0, "the damping should dissipate most of the energy");
}

#[test]
fn on_the_simulated_robot_the_arm_holds_its_pose_and_yields_to_a_push_with_its_stiffness() {
    use edan_hw::*;
    let model = arm();
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/open_floor.toml");
    // Joint friction off: with it, the impedance has a dead band (about 8 mm in this pose)
    // and the stiffness cannot be read off the deflection.
    let mut scene = edan_sim::scene::Scene::load(p).unwrap();
    scene.robot.joint_friction = [0.0; 8];
    let mut r = edan_sim::backend::SimRobot::new(edan_sim::world::SimWorld::new(scene).unwrap());
    r.configure().unwrap();
    r.activate().unwrap();
    let ee = model.frame_id(edan::FRAME_EE).unwrap();
    let mut law = WholeBodyImpedance::new(&model, cfg(), ee, model.frame_id(edan::FRAME_ELBOW).unwrap());
    let q0 = r.read_arm().unwrap().q;
    let t = target_at(&model, &q0, [0.0; 3]);
    let mut d = Data::new(&model);
    let mut ee_in_c = |q: &[f64]| {
        forward_kinematics(&model, &mut d, q);
        update_frame_placement(&model, &mut d, ee).trans
    };
    let mut run = |r: &mut edan_sim::backend::SimRobot, n: usize| {
        for _ in 0..n {
            let s = r.read_arm().unwrap();
            law.update(&model, &s.q, &s.dq, &t);
            let mut cmd = ArmCommand::default();
            cmd.tau.copy_from_slice(law.out.tau.as_slice());
            r.write_arm(&cmd).unwrap();
            r.step();
        }
    };
    run(&mut r, 1500);
    let held = ee_in_c(&r.read_arm().unwrap().q);
    let drift = (held - t.x_ee_d.trans).norm();
    println!("holding against gravity: end-effector {drift:.4} m from its target");
    assert!(drift < 0.005, "the arm should hold its pose against gravity ({drift} m)");
    // Push the hand with 20 N sideways (+y of the floor; the chair faces +x).
    let hand = r.sim.robot.bodies[r.sim.robot.model.frames[r.sim.ee_frame].parent];
    let at = r.sim.world.bodies[hand].center_of_mass();
    r.sim.external_forces.push((hand, edan_sim::rapier::math::Vector::new(0.0, 20.0, 0.0), at));
    run(&mut r, 2000);
    let pushed = ee_in_c(&r.read_arm().unwrap().q);
    let dy = pushed.y - held.y;
    println!("20 N push: {dy:.4} m sideways (K = 500 N/m gives {:.4} m)", 20.0 / 500.0);
    assert!((dy - 0.04).abs() < 0.006, "deflection {dy} m");
    r.sim.external_forces.clear();
    run(&mut r, 2000);
    let back = ee_in_c(&r.read_arm().unwrap().q);
    println!("released: {:.4} m from the held pose", (back - held).norm());
    assert!((back - held).norm() < 0.002, "returns to its pose");
}
