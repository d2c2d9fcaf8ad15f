//! Whole-body control mode closed on the simulated EDAN (paper Sec. III-A, Fig. 8): the
//! end-effector target moves forward in the floor frame F; once the hand passes the
//! forward boundary r_x = 0.8 m in the arm base frame W, the virtual spring K_WB pushes the
//! chair through the admittance (9) and the velocity controller (8), so the hand keeps
//! following the command instead of saturating at the arm's reach.

mod common;
use common::*;
use edan_control::*;
use edan_hw::*;
use edan_model::platform::{Odometry, PlatformParams};
use edan_model::{Data, Se3, edan, forward_kinematics, update_frame_placement};

struct Result {
    hand_error_in_f: f64,
    chair_travel: f64,
    max_h1: f64,
}

fn run(whole_body: bool, secs: f64) -> Result {
    let model = arm();
    let mut r = open_floor_robot();
    let ee = model.frame_id(edan::FRAME_EE).unwrap();
    let el = model.frame_id(edan::FRAME_ELBOW).unwrap();
    let w_frame = model.frame_id(edan::FRAME_ARM_BASE).unwrap();
    let mut law = WholeBodyImpedance::new(&model, ImpedanceConfig::paper(800.0, 60.0, 0.8, 80.0, 20.0), ee, el);
    let bounds = BoundaryConfig { r_x: 0.8, x_min: 0.1, y_min: -0.6, y_max: 0.4, k_wb: [600.0, 100.0] };
    let mut adm =
        Admittance::new(AdmittanceConfig { m_adm: [60.0, 15.0], d_adm: [150.0, 30.0], eta_max: [0.6, 0.6], rate_max: [0.8, 1.5] });
    let mut plat = Platform::new(&r, scheduled());
    let params = PlatformParams::from_model(&model).unwrap();
    let mut odo = Odometry::new(params, [0.0; 3], [0.0; 2]);
    // Start: the hand 0.55 m ahead of the mount; its target in F then moves forward.
    let mut d = Data::new(&model);
    let q0 = r.read_arm().unwrap().q;
    forward_kinematics(&model, &mut d, &q0);
    let x_w = update_frame_placement(&model, &mut d, w_frame);
    let pe0 = update_frame_placement(&model, &mut d, el).trans;
    let mut target_f: Se3 = update_frame_placement(&model, &mut d, ee);
    let (dt, speed) = (1e-3, 0.12);
    let mut max_h1: f64 = 0.0;
    let x_c0 = r.sim.ground_truth().chair;
    let mut hold_target = None;
    for k in 0..(secs / dt) as usize {
        // Estimation: odometry and its velocity from the encoders.
        let (phi, eta) = plat.sense(&mut r, dt);
        odo.update(phi[0], phi[1], dt);
        // The user's command: the hand forward in F for the first 8 s.
        if k as f64 * dt < 8.0 {
            target_f.trans.x += speed * dt;
        }
        // Target in C from the odometry pose.
        let xi = odo.xi();
        let x_c_in_f = Se3::new(
            *nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), xi[2]).matrix(),
            nalgebra::Vector3::new(xi[0], xi[1], 0.0),
        );
        let target_c =
            if whole_body { x_c_in_f.inverse().mul(&target_f) } else { *hold_target.get_or_insert(x_c_in_f.inverse().mul(&target_f)) };
        let target_c = if whole_body {
            target_c
        } else {
            let mut t = target_c;
            t.trans.x += speed * (k as f64 * dt).min(8.0);
            t
        };
        let s = r.read_arm().unwrap();
        law.update(&model, &s.q, &s.dq, &ImpedanceTarget { x_ee_d: target_c, p_elbow_d: pe0 });
        let mut cmd = ArmCommand::default();
        cmd.tau.copy_from_slice(law.out.tau.as_slice());
        r.write_arm(&cmd).unwrap();
        // Platform: boundaries in W → τ_b (23) → admittance (9) → PI (8) → analog port.
        let p_ee_c = target_c.trans + nalgebra::Vector3::new(law.out.x_err[0], law.out.x_err[1], law.out.x_err[2]);
        let p_w = p_ee_c - x_w.trans;
        max_h1 = max_h1.max(h1(&bounds, p_w.x, p_w.y));
        let tau_b = if whole_body { platform_wrench(&bounds, p_w.x, p_w.y) } else { [0.0; 2] };
        let eta_d = adm.update(tau_b, dt);
        plat.drive(&mut r, eta_d, eta, dt);
        r.step();
    }
    let gt = r.sim.ground_truth();
    let hand = nalgebra::Vector3::new(gt.ee[0], gt.ee[1], gt.ee[2]);
    Result { hand_error_in_f: (hand - target_f.trans).norm(), chair_travel: (gt.chair[0] - x_c0[0]).hypot(gt.chair[1] - x_c0[1]), max_h1 }
}

#[test]
fn commanding_the_hand_beyond_r_x_drives_the_chair_and_the_hand_keeps_following() {
    let wb = run(true, 10.0);
    println!(
        "whole-body: chair moved {:.3} m, hand {:.3} m from its target in F, spring elongation h1 up to {:.3} m",
        wb.chair_travel, wb.hand_error_in_f, wb.max_h1
    );
    let arm_only = run(false, 10.0);
    println!("arm only: chair moved {:.3} m, hand {:.3} m from its target", arm_only.chair_travel, arm_only.hand_error_in_f);
    assert!(wb.max_h1 > 0.0, "the hand should reach the forward boundary");
    assert!(wb.chair_travel > 0.6, "the chair should carry the hand forward");
    assert!(wb.hand_error_in_f < 0.12, "the hand keeps following the command (error {} m)", wb.hand_error_in_f);
    assert!(arm_only.hand_error_in_f > 2.0 * wb.hand_error_in_f, "without whole-body control the arm saturates");
}
