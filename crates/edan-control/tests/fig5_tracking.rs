//! Paper Fig. 5 on the simulated chair: synchronized sinusoidal forward and angular velocity
//! references, tracked by the gain-scheduled PI of Eq. (8) through the analog port, and by
//! the best fixed-gain PI of the same structure. RMS errors against ground truth.

mod common;
use common::*;
use edan_control::*;

/// Run the sinusoidal references for `secs`; returns RMS (forward, angular) errors of the
/// ground-truth velocity after a 2 s warm-up. The arm is held where it starts by the
/// Cartesian impedance with gravity compensation, as the daemon holds it while the chair
/// drives (`SimRobot::activate` releases the brakes: without torques the arm would hang limp
/// and swing on the chair, which is what this harness did until 2026-12-12).
fn track(cfg: VelocityControlConfig, secs: f64) -> (f64, f64) {
    use edan_hw::*;
    use edan_model::{Data, edan, forward_kinematics, update_frame_placement};
    let mut r = open_floor_robot();
    let mut plat = Platform::new(&r, cfg);
    let model = arm();
    let (ee, el) = (model.frame_id(edan::FRAME_EE).unwrap(), model.frame_id(edan::FRAME_ELBOW).unwrap());
    let imp = packaged().impedance;
    let mut law = WholeBodyImpedance::new(&model, imp, ee, el);
    let mut d = Data::new(&model);
    let q0 = r.read_arm().unwrap().q;
    forward_kinematics(&model, &mut d, &q0);
    let hold =
        ImpedanceTarget { x_ee_d: update_frame_placement(&model, &mut d, ee), p_elbow_d: update_frame_placement(&model, &mut d, el).trans };
    let dt = 1e-3;
    let w = 0.6;
    let reference = |t: f64| [0.5 + 0.35 * (w * t).sin(), 0.4 * (w * t).sin()];
    let (mut se, mut sw, mut n) = (0.0, 0.0, 0usize);
    for k in 0..(secs / dt) as usize {
        let t = k as f64 * dt;
        let (_, eta) = plat.sense(&mut r, dt);
        plat.drive(&mut r, reference(t), eta, dt);
        let s = r.read_arm().unwrap();
        law.update(&model, &s.q, &s.dq, &hold);
        let mut cmd = ArmCommand::default();
        cmd.tau.copy_from_slice(law.out.tau.as_slice());
        r.write_arm(&cmd).unwrap();
        r.step();
        if t > 2.0 {
            let gt = r.sim.ground_truth().chair_eta;
            let now = reference(t + dt);
            se += (gt[0] - now[0]).powi(2);
            sw += (gt[1] - now[1]).powi(2);
            n += 1;
        }
    }
    ((se / n as f64).sqrt(), (sw / n as f64).sqrt())
}

#[test]
fn synchronized_sinusoids_are_tracked_within_the_papers_rms_and_scheduling_beats_fixed_gains() {
    // RMS against the simulator's ground truth (stricter than the encoders: it includes the
    // lateral tyre slip of this front-wheel-drive chair, which oversteers at speed and which
    // no encoder sees; that is why the angular gains are high). Paper: 0.0071 m/s, 0.0163 rad/s.
    let scheduled = scheduled();
    let (e_v, e_w) = track(scheduled, 14.0);
    println!("gain-scheduled PI: RMS {e_v:.4} m/s forward, {e_w:.4} rad/s angular (paper: 0.0071, 0.0163)");
    let (f_v, f_w) = track(VelocityControlConfig::fixed(scheduled.low, scheduled.u_max, scheduled.i_max), 14.0);
    println!("fixed PI (low-speed design point): RMS {f_v:.4} m/s forward, {f_w:.4} rad/s angular");
    assert!(e_v <= 0.0071, "forward RMS {e_v} m/s above the paper's 0.0071");
    assert!(e_w <= 0.0163, "angular RMS {e_w} rad/s above the paper's 0.0163");
    assert!(e_v < f_v && e_w < f_w, "scheduling should beat the low-speed fixed gains on both axes");
    let (z_v, z_w) = track(VelocityControlConfig::fixed(PiGains { kp: [0.0; 2], ki: [0.0; 2] }, scheduled.u_max, scheduled.i_max), 14.0);
    println!("feed-forward only: RMS {z_v:.4} m/s forward, {z_w:.4} rad/s angular");
    assert!(e_v < 0.5 * z_v && e_w < 0.5 * z_w, "feedback should at least halve the feed-forward error");
}
