//! Following mode closed on the simulated EDAN (paper Sec. III-B, Fig. 10): the arm holds
//! its pose in impedance; the momentum observer estimates the push on the hand, Eq. (24)
//! maps it to the platform, the admittance (9) turns it into a velocity and the PI (8)
//! drives the chair. A push forward moves the chair forward, and it stops when the push
//! stops.

use edan_control::*;
use edan_hw::*;
use edan_model::platform::PlatformParams;
use edan_model::{Data, Model, edan, forward_kinematics, update_frame_placement};
use edan_sim::backend::SimRobot;
use edan_sim::world::SimWorld;

#[test]
fn a_push_on_the_hand_moves_the_chair_with_it_and_the_chair_stops_after() {
    let model = Model::from_urdf_file_with(edan::default_urdf_path(), &edan::arm_options()).unwrap();
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/open_floor.toml");
    let mut r = SimRobot::new(SimWorld::from_scene_file(p).unwrap());
    r.configure().unwrap();
    r.activate().unwrap();
    let ee = model.frame_id(edan::FRAME_EE).unwrap();
    let el = model.frame_id(edan::FRAME_ELBOW).unwrap();
    let mut law =
        WholeBodyImpedance::new(&model, ImpedanceConfig { k_trans: 600.0, k_rot: 50.0, zeta: 0.8, k_elbow: 80.0, d_elbow: 20.0 }, ee, el);
    let mut obs = MomentumObserver::new(&model, 40.0);
    let mut follow = FollowingMap::new(&model, ee, 0.02);
    follow.deadband = [6.0, 2.0];
    let mut adm =
        Admittance::new(AdmittanceConfig { m_adm: [80.0, 20.0], d_adm: [120.0, 40.0], eta_max: [0.6, 0.6], rate_max: [0.8, 1.5] });
    let mut vel = VelocityController::new(VelocityControlConfig {
        low: PiGains { kp: [1.5, 1.5], ki: [4.0, 4.0] },
        high: PiGains { kp: [4.0, 2.5], ki: [12.0, 8.0] },
        v_min: 0.15,
        v_max: 0.85,
        u_max: [1.2, 1.5],
        i_max: [0.4, 0.6],
    });
    let pm = r.sim.scene.power_module.clone();
    let map = AnalogMap {
        deadband: pm.deadband,
        shaping_exponent: pm.shaping_exponent,
        max_forward: pm.max_forward,
        max_reverse: pm.max_reverse,
        max_turn: pm.max_turn,
        turn_at_max_speed: pm.turn_at_max_speed,
    };
    let port = r.sim.scene.analog_port;
    let params = PlatformParams::from_model(&model).unwrap();
    let mut dec = EncoderDecoder::new(r.sim.scene.encoders);
    let mut d = Data::new(&model);
    let q0 = r.read_arm().unwrap().q;
    forward_kinematics(&model, &mut d, &q0);
    let target =
        ImpedanceTarget { x_ee_d: update_frame_placement(&model, &mut d, ee), p_elbow_d: update_frame_placement(&model, &mut d, el).trans };
    let hand = r.sim.robot.bodies[r.sim.robot.model.frames[r.sim.ee_frame].parent];
    let mut hist = [[0.0f64; 2]; 20];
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
        let phi = dec.update(r.read_encoders().unwrap().counts);
        let old = hist[k % 20];
        hist[k % 20] = phi;
        let eta = if k >= 20 {
            let e = params.eta_from_wheel_rates((phi[0] - old[0]) / 0.02, (phi[1] - old[1]) / 0.02);
            [e[0], e[1]]
        } else {
            [0.0, 0.0]
        };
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
        let u = vel.update(eta_d, eta, dt);
        let (volts, _) = port.command_to_volts(map.to_normalized(u, eta[0]));
        r.write_analog(&AnalogCommand { stamp: r.stamp(), volts }).unwrap();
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
