//! Following mode closed on the simulated EDAN (paper Sec. III-B, Fig. 10): the arm holds
//! its pose in impedance; the momentum observer estimates the push on the hand, Eq. (24)
//! maps it to the platform, the admittance (9) turns it into a velocity and the PI (8)
//! drives the chair. A push forward moves the chair forward, and it stops when the push
//! stops.

mod common;
use common::*;
use edan_control::*;
use edan_hw::*;
use edan_model::{Data, edan, forward_kinematics, update_frame_placement};

#[test]
fn a_push_on_the_hand_moves_the_chair_with_it_and_the_chair_stops_after() {
    let model = arm();
    let mut r = open_floor_robot();
    let ee = model.frame_id(edan::FRAME_EE).unwrap();
    let el = model.frame_id(edan::FRAME_ELBOW).unwrap();
    let mut law = WholeBodyImpedance::new(&model, ImpedanceConfig::paper(600.0, 50.0, 0.8, 80.0, 20.0), ee, el);
    let mut obs = MomentumObserver::new(&model, 40.0);
    let mut follow = FollowingMap::new(&model, ee, 0.02);
    follow.deadband = [6.0, 2.0];
    let mut adm =
        Admittance::new(AdmittanceConfig { m_adm: [80.0, 20.0], d_adm: [120.0, 40.0], eta_max: [0.6, 0.6], rate_max: [0.8, 1.5] });
    let mut plat = Platform::new(&r, scheduled());
    let mut d = Data::new(&model);
    let q0 = r.read_arm().unwrap().q;
    forward_kinematics(&model, &mut d, &q0);
    let target =
        ImpedanceTarget { x_ee_d: update_frame_placement(&model, &mut d, ee), p_elbow_d: update_frame_placement(&model, &mut d, el).trans };
    let hand = r.sim.robot.bodies[r.sim.robot.model.frames[r.sim.ee_frame].parent];
    let dt = 1e-3;
    let start = r.sim.ground_truth().chair;
    let mut after_push = [0.0; 3];
    let mut peak_speed: f64 = 0.0;
    let mut peak_force: f64 = 0.0;
    for k in 0..9000 {
        let t = k as f64 * dt;
        // A person pushes the hand forward with 30 N from 1 s to 4 s.
        r.sim.external_forces.clear();
        if (1.0..4.0).contains(&t) {
            let at = r.sim.world.bodies[hand].center_of_mass();
            r.sim.external_forces.push((
                hand,
                edan_sim::rapier::math::Vector::new(
                    30.0 * r.sim.ground_truth().chair[2].cos(),
                    30.0 * r.sim.ground_truth().chair[2].sin(),
                    0.0,
                ),
                at,
            ));
        }
        let (_, eta) = plat.sense(&mut r, dt);
        let s = r.read_arm().unwrap();
        law.update(&model, &s.q, &s.dq, &target);
        let mut cmd = ArmCommand::default();
        cmd.tau.copy_from_slice(law.out.tau.as_slice());
        r.write_arm(&cmd).unwrap();
        // The observer sees the commanded torques; what else acts on the arm is external.
        let tau_ext = obs.update(&model, &s.q, &s.dq, law.out.tau.as_slice(), dt).clone();
        let (tau_b, _) = follow.platform_wrench(&model, &s.q, &tau_ext);
        peak_force = peak_force.max(tau_b[0]);
        let eta_d = adm.update(tau_b, dt);
        plat.drive(&mut r, eta_d, eta, dt);
        r.step();
        peak_speed = peak_speed.max(r.sim.ground_truth().chair_eta[0]);
        if (t - 6.0).abs() < 0.5 * dt {
            after_push = r.sim.ground_truth().chair;
        }
    }
    let end = r.sim.ground_truth();
    let moved = (after_push[0] - start[0]).hypot(after_push[1] - start[1]);
    let drift = (end.chair[0] - after_push[0]).hypot(end.chair[1] - after_push[1]);
    println!(
        "following: estimated forward force up to {peak_force:.1} N, chair up to {peak_speed:.3} m/s, moved {moved:.3} m (x {:.3}), then {drift:.4} m in the last 3 s",
        after_push[0] - start[0]
    );
    assert!(after_push[0] - start[0] > 0.3, "the chair follows the push forward");
    assert!(drift < 0.02, "the chair stops when the push stops ({drift} m)");
    assert!(end.chair_eta[0].abs() < 0.01);
    assert!((peak_force + 6.0 - 30.0).abs() < 8.0, "the observer sees about the 30 N push ({peak_force} N after the 6 N deadband)");
}
