//! edan-model's capsule and box distances (the controller's distance barrier and the
//! simulator's ground truth use them) against an independent implementation: parry, Rapier's
//! geometry library (GJK/EPA and its own closed forms), on random shapes and poses, separated
//! and penetrating.

use edan_model::Se3;
use edan_model::body::{Capsule, Cuboid, capsule_box, capsule_capsule};
use edan_sim::convert::{pose, v3};
use edan_sim::rapier::parry::query;
use edan_sim::rapier::parry::shape::{Capsule as PCapsule, Cuboid as PCuboid};
use edan_sim::rng::SimRng;
use nalgebra::Vector3;

struct Rng(SimRng);

impl Rng {
    fn new(seed: u64) -> Rng {
        Rng(SimRng::new(seed))
    }
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.0.uniform()
    }
}

fn rand_v(r: &mut Rng, s: f64) -> Vector3<f64> {
    Vector3::new(r.uniform(-s, s), r.uniform(-s, s), r.uniform(-s, s))
}

fn rand_capsule(r: &mut Rng) -> Capsule {
    let a = rand_v(r, 0.3);
    Capsule { a, b: a + rand_v(r, 0.25), radius: r.uniform(0.02, 0.15) }
}

fn parry_capsule(c: &Capsule) -> PCapsule {
    PCapsule::new(v3(&c.a), v3(&c.b), c.radius)
}

/// Golden-section minimum of a convex function on [0, 1].
fn golden(f: impl Fn(f64) -> f64) -> f64 {
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    for _ in 0..80 {
        let (m1, m2) = (lo + (hi - lo) / 3.0, hi - (hi - lo) / 3.0);
        if f(m1) <= f(m2) { hi = m2 } else { lo = m1 }
    }
    f(0.5 * (lo + hi)).min(f(0.0)).min(f(1.0))
}

/// The capsules' distance as the minimum over one axis of the distance to the other axis
/// (each a convex function: a point's distance to a segment is convex along a line).
fn nested_search(a: &Capsule, b: &Capsule) -> f64 {
    let on = |c: &Capsule, t: f64| c.a + (c.b - c.a) * t;
    golden(|s| golden(|t| (on(a, s) - on(b, t)).norm())) - a.radius - b.radius
}

#[test]
fn capsule_capsule_matches_parry() {
    let mut r = Rng::new(7);
    let (mut n_pen, mut worst) = (0, 0.0f64);
    for _ in 0..2000 {
        let (a, b) = (rand_capsule(&mut r), rand_capsule(&mut r));
        let s = capsule_capsule(&a, &b);
        let id = pose(&Se3::identity());
        let c = query::contact(&id, &parry_capsule(&a), &id, &parry_capsule(&b), 10.0).unwrap().unwrap();
        // Parry takes capsule pairs through GJK, and EPA in penetration (both to ~1e-5 m
        // separated, less deep); the exact value by nested convex searches decides to 1e-9.
        if c.dist >= 0.0 {
            worst = worst.max((s.distance - c.dist).abs());
            assert!((s.distance - c.dist).abs() < 2e-5, "distance {} vs parry {}", s.distance, c.dist);
        } else {
            assert!(s.distance < 0.0 && s.distance <= c.dist + 1e-9, "penetration {} vs parry {}", s.distance, c.dist);
        }
        let exact = nested_search(&a, &b);
        assert!((s.distance - exact).abs() < 1e-9, "distance {} vs nested search {exact}", s.distance);
        // The witness points are on the surfaces and the normal joins them.
        if s.distance > 1e-6 {
            assert!(((s.on_a - s.on_b).norm() - s.distance).abs() < 1e-9);
            assert!((s.on_a - s.on_b).normalize().dot(&s.normal) > 1.0 - 1e-9);
        } else {
            n_pen += 1;
        }
    }
    assert!(n_pen > 100, "penetrating cases tested too ({n_pen})");
    eprintln!("capsule–capsule: worst |Δd| {worst:.2e} m over 2000 pairs ({n_pen} penetrating)");
}

#[test]
fn capsule_box_matches_parry() {
    let mut r = Rng::new(11);
    let (mut n_pen, mut worst, mut n_shallow, mut shallow_worst) = (0, 0.0f64, 0, 0.0f64);
    for _ in 0..2000 {
        let c = rand_capsule(&mut r);
        let half = Vector3::new(r.uniform(0.02, 0.3), r.uniform(0.02, 0.3), r.uniform(0.02, 0.3));
        let rpy = [r.uniform(-3.0, 3.0), r.uniform(-1.5, 1.5), r.uniform(-3.0, 3.0)];
        let x = Se3::from_xyz_rpy([r.uniform(-0.1, 0.1), r.uniform(-0.1, 0.1), r.uniform(-0.1, 0.1)], rpy);
        let bx = Cuboid { pose: x, half };
        let s = capsule_box(&c, &bx);
        let id = pose(&Se3::identity());
        let pc = query::contact(&id, &parry_capsule(&c), &pose(&x), &PCuboid::new(v3(&half)), 10.0).unwrap().unwrap();
        if pc.dist >= 0.0 {
            worst = worst.max((s.distance - pc.dist).abs());
            assert!((s.distance - pc.dist).abs() < 2e-5, "distance {} vs parry {} (capsule {c:?}, box {bx:?})", s.distance, pc.dist);
        } else {
            // In penetration edan's value is the depth of the deepest axis point below its
            // nearest face, parry's the minimal translation that separates the shapes (EPA):
            // the first never exceeds the second, and they agree for the shallow contacts
            // a barrier acts on.
            n_pen += 1;
            assert!(s.distance < 0.0 && s.distance >= pc.dist - 2e-5, "penetration {} vs parry {}", s.distance, pc.dist);
            if pc.dist > -0.01 {
                n_shallow += 1;
                shallow_worst = shallow_worst.max((s.distance - pc.dist).abs());
            }
        }
    }
    assert!(n_pen > 100, "penetrating cases tested too ({n_pen})");
    eprintln!(
        "capsule–box: worst |Δd| {worst:.2e} m separated; {n_pen} penetrating, {n_shallow} shallow (< 1 cm) within {shallow_worst:.2e} m"
    );
    assert!(n_shallow > 10 && shallow_worst < 2e-3, "{n_shallow} shallow, worst {shallow_worst}");
}
