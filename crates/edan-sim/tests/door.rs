//! The door: the latch holds the leaf closed until the lever passes its release angle;
//! then a modest push opens it against hinge friction.

use edan_sim::world::SimWorld;
use rapier3d_f64::prelude::*;

fn door_world() -> SimWorld {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/door.toml");
    let mut scene = edan_sim::scene::Scene::load(p).unwrap();
    scene.camera.enabled = false;
    SimWorld::new(scene).unwrap()
}

/// Push the leaf near its handle in the opening direction with `push` N and press the
/// lever tip down with `press` N, for `secs`.
fn run(push: f64, press: f64, secs: f64) -> (f64, f64, bool) {
    let mut w = door_world();
    let d = w.door.clone().expect("the scene has a door");
    let leaf_pose = *w.world.bodies[d.leaf].position();
    // Opening direction at the free edge: the leaf normal ẑ × along, times the sign.
    let normal = Vector::new(-d.cfg.along[1], d.cfg.along[0], 0.0).normalize() * d.cfg.opening_sign;
    let push_point = leaf_pose * Vector::new(0.5 * d.cfg.width - 0.1, 0.0, 0.0);
    w.world.bodies[d.leaf].add_force_at_point(normal * push, push_point, true);
    let tip = *w.world.bodies[d.handle].position() * Vector::new(-d.cfg.handle_length, 0.0, 0.0);
    w.world.bodies[d.handle].add_force_at_point(Vector::new(0.0, 0.0, -press), tip, true);
    let mut max_lever: f64 = 0.0;
    for _ in 0..(secs / 1e-3) as usize {
        w.step();
        max_lever = max_lever.max(w.ground_truth().handle_angle);
    }
    let gt = w.ground_truth();
    (gt.door_angle, max_lever, gt.latched != 0)
}

#[test]
fn the_latch_holds_the_door_until_the_lever_passes_its_release_angle() {
    // Latched: a 100 N push does not open it.
    let (angle, lever, latched) = run(100.0, 0.0, 1.0);
    println!("push 100 N, lever free: door {angle:.4} rad, lever {lever:.3} rad, latched {latched}");
    assert!(angle.abs() < 0.01 && latched, "the latched door moved to {angle} rad");
    // Lever pressed lightly (equilibrium below the 30° release angle): still latched.
    let (angle, lever, latched) = run(100.0, 10.0, 1.0);
    println!("push 100 N, lever pressed lightly: door {angle:.4} rad, lever {:.1}°", lever.to_degrees());
    assert!(lever.to_degrees() < 30.0 && angle.abs() < 0.01 && latched);
    // Lever pressed past release: the same door opens under a 20 N push.
    let (angle, lever, latched) = run(20.0, 40.0, 2.0);
    println!("push 20 N, lever pressed fully: door {angle:.3} rad, lever {:.1}°", lever.to_degrees());
    assert!(lever.to_degrees() > 30.0, "lever reached only {}°", lever.to_degrees());
    assert!(angle > 0.2 && !latched, "the released door opened only {angle} rad");
}

#[test]
fn hinge_friction_holds_a_door_against_a_small_push() {
    // Unlatched by the lever but pushed with less than the hinge friction (1 N·m at ~0.9 m):
    // it does not move.
    let (angle, _, _) = run(0.5, 40.0, 1.0);
    assert!(angle.abs() < 0.01, "hinge friction should hold: {angle}");
}

#[test]
fn a_closer_closes_the_released_door_in_seconds_not_with_a_slam() {
    // A 15 N·m closer with the scene's hydraulic damping: opened by a push on the leaf with
    // the lever pressed, then let go at about 80°.
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/door.toml");
    let mut scene = edan_sim::scene::Scene::load(p).unwrap();
    scene.camera.enabled = false;
    scene.door.as_mut().unwrap().closer_torque = 15.0;
    let mut w = SimWorld::new(scene).unwrap();
    let d = w.door.clone().unwrap();
    let mut steps = 0;
    while w.ground_truth().door_angle < 1.4 && steps < 20_000 {
        w.external_forces.clear();
        let leaf = *w.world.bodies[d.leaf].position();
        let n = leaf.rotation * Vector::Y * d.cfg.opening_sign;
        w.external_forces.push((d.leaf, n * 60.0, leaf * Vector::new(0.5 * d.cfg.width - 0.1, 0.0, 0.0)));
        let tip = *w.world.bodies[d.handle].position() * Vector::new(-d.cfg.handle_length, 0.0, 0.0);
        w.external_forces.push((d.handle, Vector::new(0.0, 0.0, -40.0), tip));
        w.step();
        steps += 1;
    }
    assert!(w.ground_truth().door_angle >= 1.4, "opened to {}", w.ground_truth().door_angle);
    w.external_forces.clear();
    let (mut t_closed, mut w_max) = (None, 0.0f64);
    for k in 0..15_000 {
        let before = w.ground_truth().door_angle;
        w.step();
        let a = w.ground_truth().door_angle;
        if a > 0.1 && k > 1500 {
            // The swing back (not the push's overshoot just after release, nor the latch's snap).
            w_max = w_max.max(((a - before) / 1e-3).abs());
        }
        if a < 0.05 && t_closed.is_none() {
            t_closed = Some(k as f64 * 1e-3);
        }
    }
    let g = w.ground_truth();
    println!("closer: closed after {t_closed:?} s, fastest swing {w_max:.2} rad/s, latched {}", g.latched);
    let t = t_closed.expect("the closer closes the door");
    assert!(t > 2.0 && w_max < 0.8, "a damped closer: {t} s, {w_max} rad/s");
    assert!(g.latched != 0, "closed with the lever up, the latch holds it");
}
