//! The protection law: its barrier torque is the gradient of the distance it acts on (finite
//! differences of the distance through the joints), its point velocities are finite
//! differences of forward kinematics, it is idle at the packaged start pose, and the hand's
//! target never crosses the stop distance however hard it is commanded toward the body, while a
//! command away always passes.

use edan_control::{Protection, ProtectionConfig};
use edan_model::{Data, Model, Se3, edan, forward_kinematics, update_frame_placement};
use nalgebra::Vector3;

fn arm() -> Model {
    Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::arm_options()).unwrap()
}

fn protection(model: &Model, cfg: ProtectionConfig) -> Protection {
    let mut d = Data::new(model);
    forward_kinematics(model, &mut d, &[0.0; 8]);
    let seat = update_frame_placement(model, &mut d, model.frame_id(edan::FRAME_USER).unwrap());
    Protection::new(model, cfg, &seat, edan::FRAME_USER, model.frame_id(edan::FRAME_EE).unwrap()).unwrap()
}

fn at(model: &Model, p: &mut Protection, q: &[f64; 8], dq: &[f64; 8]) {
    let mut d = Data::new(model);
    forward_kinematics(model, &mut d, q);
    p.update(model, &d, dq);
}

/// The packaged scene's start pose (`assets/scenes/door.toml`).
const START: [f64; 8] = [0.0, 0.0, -0.2, 0.0, 1.9, 0.0, 0.8, 0.0];

#[test]
fn idle_and_clear_at_the_start_pose() {
    let model = arm();
    let mut p = protection(&model, ProtectionConfig::default());
    at(&model, &mut p, &START, &[0.0; 8]);
    let o = p.out;
    eprintln!(
        "start pose: arm–user {:.3} m ({} to {}), hand–user {:.3} m, arm–chair {:.3} m ({})",
        o.user.sep.distance,
        p.volumes[o.user.volume].link,
        p.user.names[o.user.obstacle],
        o.hand_user.sep.distance,
        o.chair.sep.distance,
        p.volumes[o.chair.volume].link
    );
    assert_eq!(o.active, 0, "no volume in a zone at the start pose");
    assert!(o.user.sep.distance > 0.1 && o.chair.sep.distance > p.cfg.chair_margin + p.cfg.chair_influence);
    assert!(o.tau.iter().all(|t| *t == 0.0));
    // The first joint swings the arm sideways (about x): every volume can reach the chair.
    assert!(p.volumes.iter().all(|v| v.chair_checked));
}

/// A pose with one arm volume inside the user's zone.
fn near_pose(model: &Model, p: &mut Protection) -> [f64; 8] {
    // Search the joint space (deterministic samples within the limits) for a pose whose
    // nearest arm–user distance lies inside the zone (the barrier acts) and whose chair
    // distances are outside theirs.
    let c = p.cfg;
    let mut seed = 12345u64;
    let mut uniform = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    for _ in 0..200_000 {
        let q: [f64; 8] = std::array::from_fn(|k| {
            let j = &model.joints[k + 1];
            j.lower + (j.upper - j.lower) * uniform()
        });
        at(model, p, &q, &[0.0; 8]);
        let d = p.out.user.sep.distance;
        if d > c.user_margin && d < c.user_margin + 0.8 * c.influence && p.out.chair.sep.distance > c.chair_margin + c.chair_influence {
            return q;
        }
    }
    panic!("no pose near the user found");
}

/// The barrier's potential at `q`, recomputed here from the model's volumes and the body
/// (edan-model's distance functions, not the law's code): each arm volume inside a zone
/// stores `F_m / (2ι) (m + ι − d)²`, with `d` its distance to the nearest user part and,
/// separately, to the nearest chair volume.
fn potential(model: &Model, p: &Protection, q: &[f64; 8]) -> f64 {
    use edan_model::body::{Shape, capsule_box, capsule_capsule};
    let c = p.cfg;
    let mut d = Data::new(model);
    forward_kinematics(model, &mut d, q);
    let chair: Vec<&Shape> = model.collision.iter().filter(|v| v.body == 0 && v.link != edan::FRAME_USER).map(|v| &v.shape).collect();
    let mut v_total = 0.0;
    for v in model.collision.iter().filter(|v| v.body != 0) {
        let cap = v.shape.bounding_capsule().transformed(&d.o_mi[v.body]);
        let du = p.user.parts.iter().map(|u| capsule_capsule(&cap, u).distance).fold(f64::INFINITY, f64::min);
        let dc = chair
            .iter()
            .map(|s| match s {
                Shape::Capsule(o) => capsule_capsule(&cap, o).distance,
                Shape::Cuboid(b) => capsule_box(&cap, b).distance,
            })
            .fold(f64::INFINITY, f64::min);
        for (dist, m, zone) in [(du, c.user_margin, c.influence), (dc, c.chair_margin, c.chair_influence)] {
            if dist < m + zone {
                v_total += 0.5 * c.force_at_margin / zone * (m + zone - dist).powi(2);
            }
        }
    }
    v_total
}

#[test]
fn the_barrier_torque_is_the_gradient_of_its_potential() {
    let model = arm();
    // No damping: the torque is −∂V/∂q.
    let cfg = ProtectionConfig { damping: 0.0, ..Default::default() };
    let mut p = protection(&model, cfg);
    let q = near_pose(&model, &mut p);
    at(&model, &mut p, &q, &[0.0; 8]);
    let o = p.out;
    assert!(o.active >= 1);
    eprintln!(
        "near pose: {} to {} at {:.4} m, {} volumes active, τ = {:?}",
        p.volumes[o.user.volume].link, p.user.names[o.user.obstacle], o.user.sep.distance, o.active, o.tau
    );
    let eps = 1e-6;
    let scale = o.tau.iter().fold(0.0f64, |m, t| m.max(t.abs()));
    assert!(scale > 1.0, "a torque to check");
    for k in 0..8 {
        let (mut qp, mut qm) = (q, q);
        qp[k] += eps;
        qm[k] -= eps;
        let grad = (potential(&model, &p, &qp) - potential(&model, &p, &qm)) / (2.0 * eps);
        assert!((o.tau[k] + grad).abs() < 1e-4 * scale, "joint {k}: τ {} vs −∂V/∂q {}", o.tau[k], -grad);
    }
}

#[test]
fn the_damping_acts_on_the_approach_speed_only() {
    let model = arm();
    let cfg = ProtectionConfig::default();
    let mut p = protection(&model, cfg);
    let q = near_pose(&model, &mut p);
    // A joint velocity along −∂d/∂q approaches; along +∂d/∂q it separates.
    at(&model, &mut p, &q, &[0.0; 8]);
    let still = p.out.tau;
    let f_static = still.iter().map(|t| t * t).sum::<f64>().sqrt();
    let approach: [f64; 8] = std::array::from_fn(|k| -0.2 * still[k] / f_static);
    let away: [f64; 8] = std::array::from_fn(|k| 0.2 * still[k] / f_static);
    at(&model, &mut p, &q, &approach);
    let more = p.out.tau;
    at(&model, &mut p, &q, &away);
    let same = p.out.tau;
    assert!(more.iter().zip(&still).map(|(a, b)| a * b).sum::<f64>() > 1.01 * still.iter().map(|b| b * b).sum::<f64>());
    for k in 0..8 {
        assert_eq!(same[k], still[k], "separating: no damping");
    }
}

#[test]
fn point_velocity_is_the_derivative_of_the_point() {
    let model = arm();
    let q = [0.3, -0.4, 0.2, 1.1, -0.3, 0.7, 0.2, -0.5];
    let dq = [0.2, -0.1, 0.4, 0.3, -0.5, 0.1, 0.6, -0.2];
    let mut d = Data::new(&model);
    forward_kinematics(&model, &mut d, &q);
    let body = 6;
    let x_local = Vector3::new(0.03, -0.02, 0.05);
    let x = d.o_mi[body].act_point(&x_local);
    let v = edan_control::protection::point_velocity(&model, &d, body, &x, &dq);
    let h = 1e-6;
    let qp: Vec<f64> = q.iter().zip(&dq).map(|(a, b)| a + h * b).collect();
    let qm: Vec<f64> = q.iter().zip(&dq).map(|(a, b)| a - h * b).collect();
    forward_kinematics(&model, &mut d, &qp);
    let xp = d.o_mi[body].act_point(&x_local);
    forward_kinematics(&model, &mut d, &qm);
    let xm = d.o_mi[body].act_point(&x_local);
    let fd = (xp - xm) / (2.0 * h);
    assert!((v - fd).norm() < 1e-8, "{v} vs {fd}");
}

#[test]
fn the_hand_target_stops_before_the_body_and_leaves_it_freely() {
    let model = arm();
    let cfg = ProtectionConfig::default();
    let mut p = protection(&model, cfg);
    let mut d = Data::new(&model);
    forward_kinematics(&model, &mut d, &START);
    let mut target = update_frame_placement(&model, &mut d, model.frame_id(edan::FRAME_EE).unwrap());
    // Toward the chest at 1 m/s (ten times the manual speed) for 3 s.
    let chest = p.user.parts[2].b;
    let dt = 1e-3;
    let mut limited = 0;
    for _ in 0..3000 {
        let old = target;
        let dir = (chest - target.trans).normalize();
        target.trans += dir * 1.0 * dt;
        if p.limit_target(&old, &mut target, dt) {
            limited += 1;
        }
    }
    // The hand's volumes at the target: outside the margin plus the zone.
    let stop = cfg.user_margin + cfg.influence;
    let clearance = hand_distance(&model, &p, &target);
    eprintln!("target driven at the chest: hand {clearance:.4} m from the body (stop {stop} m), {limited} ticks limited");
    assert!(limited > 100 && clearance >= stop - 1e-6 && clearance < stop + 0.02, "{clearance}");
    // Away from the body: unlimited.
    let old = target;
    let away = -(chest - target.trans).normalize();
    target.trans += away * 1e-3;
    assert!(!p.limit_target(&old, &mut target, dt));
    assert!((target.trans - old.trans - away * 1e-3).norm() < 1e-15);
}

/// The smallest distance of the hand body's volumes with the end-effector at `x_ee` to the
/// body, computed here from the model's own volumes (not the law's cached ones).
fn hand_distance(model: &Model, p: &Protection, x_ee: &Se3) -> f64 {
    let ee = model.frame_id(edan::FRAME_EE).unwrap();
    let f = &model.frames[ee];
    let body_in_c = x_ee.mul(&f.placement.inverse());
    model
        .collision
        .iter()
        .filter(|v| v.body == f.parent)
        .map(|v| {
            let c = v.shape.bounding_capsule().transformed(&body_in_c);
            p.user.parts.iter().map(|u| edan_model::body::capsule_capsule(&c, u).distance).fold(f64::INFINITY, f64::min)
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn a_target_far_from_the_body_moves_as_it_is_led() {
    // The barrier lets the clearance shrink by γ·h·dt a tick (≥ 0.75 mm at 0.15 m): a target
    // led at 0.1 m/s (0.1 mm a tick, the manual speed) from 0.15-0.35 m beyond the stop
    // distance, across the 0.2 m beyond which the search reports bounds instead of
    // distances, in seeded directions, is never limited. Before the clearance was saturated
    // there, a bound read as a distance made such a step look like centimetres less clearance
    // (and froze a door task's target for good).
    let model = arm();
    let cfg = ProtectionConfig::default();
    let mut p = protection(&model, cfg);
    let mut d = Data::new(&model);
    forward_kinematics(&model, &mut d, &START);
    let start = update_frame_placement(&model, &mut d, model.frame_id(edan::FRAME_EE).unwrap());
    let stop = cfg.user_margin + cfg.influence;
    let mut seed = 99u64;
    let mut uniform = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut tried, mut in_band) = (0, 0);
    while in_band < 2000 && tried < 100_000 {
        tried += 1;
        let old = Se3::new(start.rot, Vector3::new(0.65 + 0.4 * uniform(), -0.3 + 0.6 * uniform(), 0.9 + 0.4 * uniform()));
        let h0 = hand_distance(&model, &p, &old) - stop;
        if !(0.15..0.35).contains(&h0) {
            continue;
        }
        let dir = Vector3::new(uniform() - 0.5, uniform() - 0.5, uniform() - 0.5).normalize();
        let mut target = Se3::new(old.rot, old.trans + dir * 1e-4);
        in_band += 1;
        let proposed = target;
        let limited = p.limit_target(&old, &mut target, 1e-3);
        assert!(
            !limited && target.trans == proposed.trans,
            "a step {h0:.3} m beyond the stop was limited to {:?}",
            target.trans - old.trans
        );
    }
    assert!(in_band >= 2000, "only {in_band} samples in the band");
}
