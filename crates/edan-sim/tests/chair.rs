//! The chair on its wheels: odometry from edan-model fed the simulated encoder ticks against
//! ground truth (paper Fig. 4: under 1 cm per metre), and the power module's deadband,
//! ramps and speed-dependent response seen through the whole simulated chair.

use edan_hw::units::angle_to_counts;
use edan_hw::{EncoderConfig, EncoderDecoder};
use edan_model::platform::{Odometry, PlatformParams};
use edan_sim::world::SimWorld;

fn scene_path(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes").join(name)
}

/// Drive with normalized commands `u(t)` for `secs`, odometry from encoder ticks; returns
/// (distance travelled by ground truth, final position error, largest position error).
fn drive(u: impl Fn(f64) -> [f64; 2], secs: f64) -> (f64, f64, f64, SimWorld) {
    let mut w = SimWorld::from_scene_file(scene_path("open_floor.toml")).unwrap();
    let params = PlatformParams::from_model(&w.robot.model).unwrap();
    let enc = EncoderConfig::default();
    let mut dec = EncoderDecoder::new(enc);
    let gt0 = w.ground_truth();
    let mut odo = Odometry::new(params, gt0.chair, [0.0, 0.0]);
    let (mut dist, mut worst) = (0.0, 0.0f64);
    let mut last = gt0.chair;
    let port = w.scene.analog_port;
    let steps = (secs / w.scene.sim.dt) as usize;
    for k in 0..steps {
        let t = k as f64 * w.scene.sim.dt;
        let (volts, _) = port.command_to_volts(u(t));
        w.analog_volts = volts;
        w.step();
        let counts = [angle_to_counts(w.joint(w.map.wheels[0]).0, &enc, 0), angle_to_counts(w.joint(w.map.wheels[1]).0, &enc, 1)];
        let phi = dec.update(counts);
        odo.update(phi[0], phi[1], w.scene.sim.dt);
        let gt = w.ground_truth();
        dist += (gt.chair[0] - last[0]).hypot(gt.chair[1] - last[1]);
        last = gt.chair;
        let e = (odo.qb[0] - gt.chair[0]).hypot(odo.qb[1] - gt.chair[1]);
        worst = worst.max(e);
    }
    let gt = w.ground_truth();
    let e = (odo.qb[0] - gt.chair[0]).hypot(odo.qb[1] - gt.chair[1]);
    (dist, e, worst, w)
}

#[test]
fn odometry_drift_is_under_one_centimetre_per_metre() {
    let cases: [(&str, Box<dyn Fn(f64) -> [f64; 2]>, f64); 3] = [
        ("straight", Box::new(|_| [0.8, 0.0]), 8.0),
        ("curve", Box::new(|_| [0.7, 0.5]), 10.0),
        ("turning", Box::new(|t| [0.6 * (0.4 * t).sin().abs() + 0.2, 0.8 * (0.7 * t).sin()]), 12.0),
    ];
    for (name, u, secs) in cases {
        let (dist, e_final, worst, _) = drive(u, secs);
        println!(
            "{name}: {dist:.2} m travelled, odometry error {e_final:.4} m at the end, {worst:.4} m worst ({:.2} mm/m)",
            1000.0 * worst / dist
        );
        assert!(dist > 2.0, "{name}: the chair should travel (went {dist} m)");
        assert!(worst < 0.01 * dist, "{name}: drift {worst} m over {dist} m");
    }
}

#[test]
fn odometry_drifts_when_the_tyres_are_off_nominal() {
    // The drift comes from the effective rolling radius (ROBOT.md): with a 2 % smaller
    // rolling radius the same straight drive must exceed 1 cm/m — the test can fail.
    let mut scene = edan_sim::scene::Scene::load(scene_path("open_floor.toml")).unwrap();
    scene.tyres.rolling_radius_scale = 0.98;
    let mut w = SimWorld::new(scene).unwrap();
    let (volts, _) = w.scene.analog_port.command_to_volts([0.8, 0.0]);
    w.analog_volts = volts;
    let params = PlatformParams::from_model(&w.robot.model).unwrap();
    let mut odo = Odometry::new(params, w.ground_truth().chair, [0.0; 2]);
    for _ in 0..6000 {
        w.step();
        odo.update(w.joint(w.map.wheels[0]).0, w.joint(w.map.wheels[1]).0, 1e-3);
    }
    let gt = w.ground_truth();
    let e = (odo.qb[0] - gt.chair[0]).hypot(odo.qb[1] - gt.chair[1]);
    assert!(e > 0.01 * gt.chair[0], "error {e} over {} m", gt.chair[0]);
}

#[test]
fn power_module_deadband_ramps_and_speed_dependent_response() {
    // Inside the deadband nothing moves.
    let (dist, _, _, w) = drive(|_| [0.06, 0.05], 2.0);
    assert!(dist < 1e-3, "moved {dist} m inside the deadband");
    assert_eq!(w.power.v_ref, 0.0);
    // A full-forward step: the speed rises along the acceleration ramp (0.8 m/s²), not at once.
    let mut w = SimWorld::from_scene_file(scene_path("open_floor.toml")).unwrap();
    let (volts, _) = w.scene.analog_port.command_to_volts([1.0, 0.0]);
    w.analog_volts = volts;
    let mut speed_at = Vec::new();
    let mut ref_at = Vec::new();
    for k in 1..=3000 {
        w.step();
        if k % 500 == 0 {
            speed_at.push(w.ground_truth().chair_eta[0]);
            ref_at.push(w.power.v_ref);
        }
    }
    println!("after a full-forward step, every 0.5 s: reference {ref_at:?}, chair speed {speed_at:?}");
    assert!((ref_at[0] - 0.4).abs() < 1e-9 && (ref_at[1] - 0.8).abs() < 1e-9, "the reference follows the 0.8 m/s² ramp");
    assert!(speed_at[0] < ref_at[0], "the chair lags its ramped reference");
    let slope = speed_at[1] - speed_at[0];
    assert!((slope - 0.4).abs() < 0.12, "the chair accelerates along the ramp: {slope} m/s per 0.5 s");
    // Speed-dependent response: the same 0.1 m/s step takes longer to follow at high speed
    // (the power module's wheel loops soften with speed).
    let rise_time = |v0: f64, v1: f64| -> f64 {
        let mut w = SimWorld::from_scene_file(scene_path("open_floor.toml")).unwrap();
        let pm = w.scene.power_module.input_map;
        // Invert deadband and shaping: v/v_max = ((u − db)/(1 − db))^γ.
        let u_of = |v: f64| pm.deadband + (1.0 - pm.deadband) * (v / pm.max_forward).powf(1.0 / pm.shaping_exponent);
        w.analog_volts = w.scene.analog_port.command_to_volts([u_of(v0), 0.0]).0;
        for _ in 0..5000 {
            w.step();
        }
        let start = w.ground_truth().chair_eta[0];
        w.analog_volts = w.scene.analog_port.command_to_volts([u_of(v1), 0.0]).0;
        for k in 1..5000 {
            w.step();
            if w.ground_truth().chair_eta[0] >= start + 0.63 * (v1 - v0) {
                return k as f64 * 1e-3;
            }
        }
        f64::INFINITY
    };
    let (slow, fast) = (rise_time(0.2, 0.3), rise_time(0.8, 0.9));
    println!("time to 63 % of a 0.1 m/s step: at 0.2 m/s {slow:.3} s, at 0.8 m/s {fast:.3} s");
    assert!(fast > 1.3 * slow, "the chair should answer more slowly at speed");
    // Leaving the voltage band stops the chair and latches.
    w.analog_volts = [9.6, 6.0];
    for _ in 0..2000 {
        w.step();
    }
    assert!(w.power.fault && w.ground_truth().chair_eta[0].abs() < 0.02, "fault stop: {:?}", w.ground_truth().chair_eta);
}

/// A stopped chair under a sustained push (an arm leaning on a door, a closer leaning on the
/// chair): what its wheels do not see — the ground truth's motion beyond the odometry of the
/// exact wheel angles — is the tyres' deflection, millimetres that do not grow with time. A
/// tyre whose force comes from its slip velocity alone creeps instead, at `v_s·F/μN`, for as
/// long as the push lasts (6 cm and 0.16 rad in 30 s here). The drive wheels are braked, as a
/// parked chair's are (the simulated power module has no parking brake of its own: its wheel
/// loops alone let a wheel turn under a sustained torque, which the encoders do see).
#[test]
fn a_stopped_chair_under_a_sustained_push_holds_on_its_tyres() {
    let mut w = SimWorld::from_scene_file(scene_path("open_floor.toml")).unwrap();
    let params = PlatformParams::from_model(&w.robot.model).unwrap();
    w.analog_volts = w.scene.analog_port.command_to_volts([0.0, 0.0]).0;
    for _ in 0..1000 {
        w.step();
    }
    let chair = w.robot.bodies[w.robot.model.frames[w.robot.model.frame_id(edan_model::edan::FRAME_CHAIR).unwrap()].parent];
    let wheels = w.map.wheels;
    w.robot.set_brakes(&wheels, true);
    // The tread springs act explicitly: each contact direction's √(k/m_eff)·dt below the cap
    // of ½ the simulator enforces (the explicit step's own bound is 2), so the scene's values
    // are the ones simulated (drive rolling and lateral, caster rolling and lateral).
    let (p, m) = (w.tyres.p, w.tyres.m_eff);
    for (k, m) in [(p.k_drive[0], m[0]), (p.k_drive[1], m[3]), (p.k_caster, m[1]), (p.k_caster, m[2])] {
        let wdt = (k / m).sqrt() * w.scene.sim.dt;
        println!("tread spring {k} N/m on {m:.3} kg: ω·dt = {wdt:.3}");
        assert!(wdt < 0.5, "an explicit tread spring near its stability bound: ω·dt = {wdt}");
    }
    let mut odo = Odometry::new(params, w.ground_truth().chair, [w.joint(w.map.wheels[0]).0, w.joint(w.map.wheels[1]).0]);
    // Unseen motion: ground truth against the wheels' odometry, position and heading.
    let unseen = |w: &SimWorld, odo: &Odometry| {
        let gt = w.ground_truth().chair;
        ((gt[0] - odo.qb[0]).hypot(gt[1] - odo.qb[1]), (gt[2] - odo.qb[2]).abs())
    };
    let mut at = Vec::new();
    for k in 1..=30_000 {
        // 80 N sideways at the seat and 60 N forward 0.3 m to the right of the chair's
        // centre (18 N·m of yaw): a push the tyres (μN ≈ 0.9 × 500 N each) hold.
        let gt = w.ground_truth().chair;
        let (s, c) = gt[2].sin_cos();
        let p = |x: f64, y: f64| edan_sim::rapier::math::Vector::new(gt[0] + c * x - s * y, gt[1] + s * x + c * y, 0.5);
        let d = |x: f64, y: f64| edan_sim::rapier::math::Vector::new(c * x - s * y, s * x + c * y, 0.0);
        w.external_forces = vec![(chair, d(0.0, 80.0), p(0.0, 0.0)), (chair, d(60.0, 0.0), p(0.0, -0.3))];
        w.step();
        odo.update(w.joint(w.map.wheels[0]).0, w.joint(w.map.wheels[1]).0, w.scene.sim.dt);
        if k % 10_000 == 0 {
            at.push(unseen(&w, &odo));
        }
    }
    println!("unseen motion after 10, 20, 30 s of the push (m, rad): {at:?}");
    let (d30, y30) = at[2];
    let (d10, y10) = at[0];
    // The tread deflects F/k: 80 N over two drive tyres at 40 kN/m sideways is 1 mm, the
    // yaw's ±35–65 N at 60 kN/m about 1 mm over a half-track of 0.26 m, 4 mrad: a few of them.
    assert!(d30 < 5e-3 && y30 < 1e-2, "the tyres should hold within their deflection: {d30} m, {y30} rad");
    assert!(d30 - d10 < 5e-4 && y30 - y10 < 5e-4, "the unseen motion grew from 10 s to 30 s: {at:?}");
}

/// A scene's tread far stiffer than the explicit step can carry is capped at its bound: the
/// chair still drives, stays finite and holds.
#[test]
fn an_overstiff_tread_stays_stable() {
    let mut scene = edan_sim::scene::Scene::load(scene_path("open_floor.toml")).unwrap();
    scene.tyres.stiffness = 1e12;
    scene.tyres.lateral_stiffness = 1e12;
    scene.tyres.caster_stiffness = 1e12;
    let mut w = SimWorld::new(scene).unwrap();
    w.analog_volts = w.scene.analog_port.command_to_volts([0.6, 0.4]).0;
    for _ in 0..3000 {
        w.step();
    }
    w.analog_volts = w.scene.analog_port.command_to_volts([0.0, 0.0]).0;
    for _ in 0..2000 {
        w.step();
    }
    let gt = w.ground_truth();
    assert!(gt.chair.iter().all(|x| x.is_finite()) && gt.chair[0] > 0.3, "the chair should have driven on: {:?}", gt.chair);
    assert!(gt.chair_eta[0].abs() < 0.01 && gt.chair_eta[1].abs() < 0.01, "and stopped: {:?}", gt.chair_eta);
}
