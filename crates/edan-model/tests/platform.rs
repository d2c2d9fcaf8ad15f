//! The (2,0) platform of Eq. (6) and odometry: analytic paths, and the rolling constraints
//! checked against the 3D kinematics of the whole-body URDF model (an independent path).

mod common;
use common::*;
use edan_model::platform::*;
use edan_model::whole_body::WholeBody;
use edan_model::*;
use nalgebra::{Vector2, Vector3};
use std::f64::consts::PI;

fn params() -> PlatformParams {
    PlatformParams::from_model(&arm()).unwrap()
}

#[test]
fn parameters_read_off_the_urdf_match_robot_md() {
    let p = params();
    assert!((p.wheel_radius - 0.175).abs() < 1e-12);
    assert!((p.track - 0.52).abs() < 1e-12);
    for c in p.casters {
        assert!((c.px + 0.48).abs() < 1e-12 && (c.trail - 0.05).abs() < 1e-12 && (c.radius - 0.10).abs() < 1e-12);
    }
    assert!(p.casters[0].py < 0.0 && p.casters[1].py > 0.0, "caster 3 right, caster 4 left");
}

/// Drive the odometry with wheel angles produced by a constant η over `n` ticks of `dt`.
fn drive(odo: &mut Odometry, eta: Vector2<f64>, secs: f64, n: usize) {
    let rates = odo.params.wheel_rates_from_eta(&eta);
    let dt = secs / n as f64;
    let (mut p1, mut p2) = (odo.qb[5], odo.qb[6]);
    odo.update(p1, p2, dt);
    for _ in 0..n {
        p1 += rates[0] * dt;
        p2 += rates[1] * dt;
        odo.update(p1, p2, dt);
    }
}

#[test]
fn straight_line_and_pure_rotation() {
    let p = params();
    let mut odo = Odometry::new(p, [0.0, 0.0, 0.3], [0.0, 0.0]);
    drive(&mut odo, Vector2::new(0.8, 0.0), 2.5, 2500);
    let xi = odo.xi();
    assert!((xi[0] - 2.0 * 0.3f64.cos()).abs() < 1e-12 && (xi[1] - 2.0 * 0.3f64.sin()).abs() < 1e-12 && (xi[2] - 0.3).abs() < 1e-15);
    assert!((odo.eta - Vector2::new(0.8, 0.0)).norm() < 1e-9);
    let mut odo = Odometry::new(p, [1.0, -2.0, 0.0], [0.0, 0.0]);
    drive(&mut odo, Vector2::new(0.0, 1.2), PI / 1.2, 1000);
    let xi = odo.xi();
    assert!((xi[0] - 1.0).abs() < 1e-12 && (xi[1] + 2.0).abs() < 1e-12 && (xi[2] - PI).abs() < 1e-12);
}

#[test]
fn circles_of_known_radius_are_exact_even_with_coarse_ticks() {
    // A circle of radius R: with 12 ticks per turn, exact arc integration still lands on the
    // circle; forward Euler would be off by centimetres.
    let p = params();
    for &(radius, omega) in &[(1.5f64, 0.5f64), (0.4, 1.0), (-2.0, -0.3)] {
        let eta = Vector2::new(radius * omega, omega);
        let mut odo = Odometry::new(p, [0.0, 0.0, 0.0], [0.0, 0.0]);
        let period = 2.0 * PI / omega.abs();
        let rates = p.wheel_rates_from_eta(&eta);
        let (mut p1, mut p2) = (0.0, 0.0);
        odo.update(0.0, 0.0, 0.0);
        let dt = period / 12.0;
        for k in 1..=12 {
            p1 += rates[0] * dt;
            p2 += rates[1] * dt;
            odo.update(p1, p2, dt);
            let th = omega * dt * k as f64;
            let (x, y) = (radius * th.sin(), radius * (1.0 - th.cos()));
            assert!((odo.qb[0] - x).abs() < 1e-12 && (odo.qb[1] - y).abs() < 1e-12, "R = {radius}: tick {k} off the circle");
        }
        // The same data through forward Euler is far off: the exactness is what is tested.
        let (mut x, mut y, mut th, mut worst) = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        for k in 1..=12 {
            x += eta[0] * dt * th.cos();
            y += eta[0] * dt * th.sin();
            th += eta[1] * dt;
            let t = omega * dt * k as f64;
            worst = worst.max((x - radius * t.sin()).hypot(y - radius * (1.0 - t.cos())));
        }
        assert!(worst > 0.05 * radius.abs(), "forward Euler should be off the circle here, was {worst}");
    }
}

#[test]
fn casters_settle_to_the_direction_of_travel() {
    let p = params();
    let mut odo = Odometry::new(p, [0.0; 3], [1.2, -2.5]);
    drive(&mut odo, Vector2::new(0.5, 0.0), 4.0, 4000);
    assert!(odo.qb[3].abs() < 1e-6 && odo.qb[4].abs() < 1e-6, "casters after 2 m forward: {:?}", &odo.qb[3..5]);
    // On a circle the casters settle so that their contact points roll tangentially about
    // the instantaneous centre of rotation (0, R) in C.
    let (radius, omega) = (1.0, 0.4);
    drive(&mut odo, Vector2::new(radius * omega, omega), 20.0, 20000);
    for k in 0..2 {
        let c = p.casters[k];
        let b = odo.qb[3 + k];
        let q = Vector3::new(c.px - c.trail * b.cos(), c.py - c.trail * b.sin(), 0.0);
        let v_q = Vector3::new(0.0, 0.0, omega).cross(&(q - Vector3::new(0.0, radius, 0.0)));
        let lateral = v_q.dot(&Vector3::new(-b.sin(), b.cos(), 0.0));
        assert!(lateral.abs() < 1e-6, "caster {}: lateral contact velocity {lateral}", 3 + k);
    }
}

#[test]
fn s_of_eq6_satisfies_every_wheel_contact_constraint_in_3d() {
    // Independent check of Σ, B(β), E(β): with ẏ = S(q_b) η, the material point of each
    // wheel at its contact with the floor must have zero velocity in the 3D whole-body model.
    let wb = WholeBody::from_urdf_file(edan::default_urdf_path().unwrap()).unwrap();
    let mut wd = wb.data();
    let mut rng = Rng::new(9);
    let wheels = ["wheel_right", "wheel_left", "caster_right_wheel", "caster_left_wheel"];
    let radii = [wb.params.wheel_radius, wb.params.wheel_radius, wb.params.casters[0].radius, wb.params.casters[1].radius];
    for _ in 0..100 {
        let mut y = [0.0; 17];
        for (k, v) in y.iter_mut().enumerate() {
            *v = if k < 9 { rng.uniform(-3.0, 3.0) } else { rng.uniform(-1.0, 1.0) };
        }
        let mut nu = [0.0; 10];
        for v in nu.iter_mut() {
            *v = rng.uniform(-1.0, 1.0);
        }
        wb.reduced_dynamics(&mut wd, &y, &nu);
        let model = &wb.model;
        forward_kinematics_vel(model, &mut wd.data, &wd.y_tree.clone(), &wd.ydot_tree.clone());
        for (w, r) in wheels.iter().zip(radii) {
            let fid = model.frame_id(w).unwrap();
            let x = update_frame_placement(model, &mut wd.data, fid);
            let contact = x.trans - Vector3::new(0.0, 0.0, r);
            let v0 = wd.data.ov[model.frames[fid].parent];
            let vel = Vector3::new(v0[0], v0[1], v0[2]) + Vector3::new(v0[3], v0[4], v0[5]).cross(&contact);
            assert!(vel.norm() < 1e-12, "{w}: contact point slips at {vel:?}");
        }
    }
}

#[test]
fn s_dot_matches_finite_differences() {
    let p = params();
    let mut rng = Rng::new(10);
    for _ in 0..100 {
        let mut qb = [0.0; 9];
        for v in qb.iter_mut() {
            *v = rng.uniform(-3.0, 3.0);
        }
        let eta = Vector2::new(rng.uniform(-1.0, 1.0), rng.uniform(-1.0, 1.0));
        let qbdot = platform_s(&p, &qb) * eta;
        let h = 1e-6;
        let shift = |a: f64| {
            let mut q = qb;
            for i in 0..9 {
                q[i] += a * qbdot[i];
            }
            platform_s(&p, &q)
        };
        let fd = (shift(h) - shift(-h)) / (2.0 * h);
        assert!((fd - platform_s_dot(&p, &qb, &eta)).amax() < 1e-7);
    }
}

#[test]
fn invalid_platform_parameters_are_rejected_by_name() {
    let mut p = params();
    p.track = 0.0;
    let e = p.validate().unwrap_err().to_string();
    assert!(e.contains("track"), "{e}");
    let mut p = params();
    p.casters[1].trail = f64::NAN;
    assert!(p.validate().unwrap_err().to_string().contains("casters[1].trail"));
}
