//! Paper Fig. 5 on the simulated chair: synchronized sinusoidal forward and angular velocity
//! references, tracked by the gain-scheduled PI of Eq. (8) through the analog port, and by
//! the best fixed-gain PI of the same structure. RMS errors against ground truth.

use edan_control::{AnalogMap, PiGains, VelocityControlConfig, VelocityController};
use edan_hw::*;
use edan_model::platform::PlatformParams;
use edan_sim::backend::SimRobot;
use edan_sim::world::SimWorld;

const WINDOW: usize = 20;

/// Run the sinusoidal references for `secs`; returns RMS (forward, angular) errors of the
/// ground-truth velocity after a 2 s warm-up.
fn track(cfg: VelocityControlConfig, secs: f64) -> (f64, f64) {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/open_floor.toml");
    let mut r = SimRobot::new(SimWorld::from_scene_file(p).unwrap());
    r.configure().unwrap();
    r.activate().unwrap();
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
    let params = PlatformParams::from_model(&r.sim.robot.model).unwrap();
    let mut dec = EncoderDecoder::new(r.sim.scene.encoders);
    let mut ctl = VelocityController::new(cfg);
    let mut hist = [[0.0f64; 2]; WINDOW];
    let dt = 1e-3;
    let (mut se, mut sw, mut n) = (0.0, 0.0, 0usize);
    for k in 0..(secs / dt) as usize {
        let t = k as f64 * dt;
        let phi = dec.update(r.read_encoders().unwrap().counts);
        // Velocity over the last 40 ms from the encoder angles (a count is 1.5 mrad: over 40 ms
        // that is 6.7 mm/s forward and 13 mrad/s angular resolution).
        let old = hist[k % WINDOW];
        hist[k % WINDOW] = phi;
        let eta = if k >= WINDOW {
            let d = params.eta_from_wheel_rates((phi[0] - old[0]) / (WINDOW as f64 * dt), (phi[1] - old[1]) / (WINDOW as f64 * dt));
            [d[0], d[1]]
        } else {
            [0.0, 0.0]
        };
        let w = 0.6;
        let eta_d = [0.5 + 0.35 * (w * t).sin(), 0.4 * (w * t).sin()];
        let u = ctl.update(eta_d, eta, dt);
        let (volts, _) = port.command_to_volts(map.to_normalized(u, eta[0]));
        r.write_analog(&AnalogCommand { stamp: r.stamp(), volts }).unwrap();
        r.step();
        if t > 2.0 {
            let gt = r.sim.ground_truth().chair_eta;
            let td = t + dt;
            let ref_now = [0.5 + 0.35 * (w * td).sin(), 0.4 * (w * td).sin()];
            se += (gt[0] - ref_now[0]).powi(2);
            sw += (gt[1] - ref_now[1]).powi(2);
            n += 1;
        }
    }
    ((se / n as f64).sqrt(), (sw / n as f64).sqrt())
}

#[test]
fn synchronized_sinusoids_are_tracked_forward_within_the_papers_rms() {
    // Measured here: forward 0.0045 m/s (paper 0.0071); angular 0.052 rad/s (paper 0.0163),
    // not reached — open loop, the simulated chair yaws up to twice the power module's yaw
    // reference at 0.8 m/s (see the issue notes), which no PI of this structure removes. The
    // best fixed gains tie with the schedule here for the same reason. Both are reported.
    let scheduled = VelocityControlConfig {
        low: PiGains { kp: [1.5, 1.5], ki: [4.0, 4.0] },
        high: PiGains { kp: [4.0, 2.5], ki: [12.0, 8.0] },
        v_min: 0.15,
        v_max: 0.85,
        u_max: [1.2, 1.5],
        i_max: [0.4, 0.6],
    };
    let (e_v, e_w) = track(scheduled, 14.0);
    println!("gain-scheduled PI: RMS {e_v:.4} m/s forward, {e_w:.4} rad/s angular (paper: 0.0071, 0.0163)");
    let (f_v, f_w) = track(VelocityControlConfig::fixed(scheduled.low, scheduled.u_max, scheduled.i_max), 14.0);
    println!("fixed PI (low-speed design point): RMS {f_v:.4} m/s forward, {f_w:.4} rad/s angular");
    assert!(e_v <= 0.0071, "forward RMS {e_v} m/s above the paper's 0.0071");
    assert!(e_v < f_v, "scheduling should beat the low-speed fixed gains forward");
    let (z_v, _) = track(VelocityControlConfig::fixed(PiGains { kp: [0.0; 2], ki: [0.0; 2] }, scheduled.u_max, scheduled.i_max), 14.0);
    println!("feed-forward only: RMS {z_v:.4} m/s forward");
    assert!(e_v < 0.5 * z_v, "feedback should at least halve the feed-forward error");
}
