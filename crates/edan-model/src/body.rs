//! Volumes for distance checks: capsules and boxes, their signed distances and witness
//! points, the robot's collision volumes from its URDF, and the seated user's body.
//!
//! The controller (the safety layer's distance barrier) and the simulator (the user's body in
//! the seat) take the same [`SeatedUser`]: capsules for the head, neck, torso, upper arms,
//! forearms, thighs and shins of a seated adult, placed in the URDF's seat frame U.
//!
//! Distances are signed (negative: penetration depth) and every query returns its witness
//! points, so a barrier has a gradient even in contact. Capsule–capsule is the closed-form
//! segment–segment closest-point problem [Ericson 2005, Sec. 5.1.9]; capsule–box minimizes the
//! box's signed distance along the segment, a convex function of the segment parameter
//! (golden-section search). No allocation.

use crate::error::{ModelError, Result};
use crate::model::{FrameKind, JointIndex, Model};
use crate::spatial::Se3;
use nalgebra::Vector3;

/// A capsule: the points within `radius` of the segment `a`–`b`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capsule {
    /// One end of the axis, m.
    pub a: Vector3<f64>,
    /// The other end, m (equal to `a` for a sphere).
    pub b: Vector3<f64>,
    /// Radius, m.
    pub radius: f64,
}

/// An oriented box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cuboid {
    /// Pose of the box's centre frame.
    pub pose: Se3,
    /// Half extents along the box's axes, m.
    pub half: Vector3<f64>,
}

impl Capsule {
    /// The capsule moved by `x` (its points expressed in the frame `x` maps into).
    pub fn transformed(&self, x: &Se3) -> Capsule {
        Capsule { a: x.act_point(&self.a), b: x.act_point(&self.b), radius: self.radius }
    }
}

impl Cuboid {
    /// The box moved by `x`.
    pub fn transformed(&self, x: &Se3) -> Cuboid {
        Cuboid { pose: x.mul(&self.pose), half: self.half }
    }
}

/// The result of a distance query between volumes A and B.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Separation {
    /// Signed distance between the surfaces, m (negative: the penetration depth).
    pub distance: f64,
    /// Witness point on A's surface.
    pub on_a: Vector3<f64>,
    /// Witness point on B's surface.
    pub on_b: Vector3<f64>,
    /// Unit normal from B toward A: moving A along it increases the distance.
    pub normal: Vector3<f64>,
}

/// Closest points of the segments `p1 q1` and `p2 q2`: their parameters `(s, t)` in [0, 1]
/// [Ericson 2005, Sec. 5.1.9].
pub fn closest_segment_params(p1: &Vector3<f64>, q1: &Vector3<f64>, p2: &Vector3<f64>, q2: &Vector3<f64>) -> (f64, f64) {
    const EPS: f64 = 1e-12;
    let d1 = q1 - p1;
    let d2 = q2 - p2;
    let r = p1 - p2;
    let a = d1.dot(&d1);
    let e = d2.dot(&d2);
    let f = d2.dot(&r);
    if a <= EPS && e <= EPS {
        return (0.0, 0.0);
    }
    if a <= EPS {
        return (0.0, (f / e).clamp(0.0, 1.0));
    }
    let c = d1.dot(&r);
    if e <= EPS {
        return ((-c / a).clamp(0.0, 1.0), 0.0);
    }
    let b = d1.dot(&d2);
    let denom = a * e - b * b;
    let mut s = if denom > EPS * a * e { ((b * f - c * e) / denom).clamp(0.0, 1.0) } else { 0.0 };
    let mut t = (b * s + f) / e;
    if t < 0.0 {
        t = 0.0;
        s = (-c / a).clamp(0.0, 1.0);
    } else if t > 1.0 {
        t = 1.0;
        s = ((b - c) / a).clamp(0.0, 1.0);
    }
    (s, t)
}

/// A unit vector along `v`, or `fallback` when `v` is (nearly) zero.
fn unit_or(v: &Vector3<f64>, fallback: Vector3<f64>) -> Vector3<f64> {
    let n = v.norm();
    if n > 1e-12 { v / n } else { fallback }
}

/// Signed distance between two capsules, with witness points.
pub fn capsule_capsule(a: &Capsule, b: &Capsule) -> Separation {
    let (s, t) = closest_segment_params(&a.a, &a.b, &b.a, &b.b);
    let ca = a.a + (a.b - a.a) * s;
    let cb = b.a + (b.b - b.a) * t;
    let n = unit_or(&(ca - cb), Vector3::z());
    Separation { distance: (ca - cb).norm() - a.radius - b.radius, on_a: ca - n * a.radius, on_b: cb + n * b.radius, normal: n }
}

/// Signed distance from point `p` to the box, the closest surface point and the outward
/// normal there.
pub fn point_box(p: &Vector3<f64>, bx: &Cuboid) -> (f64, Vector3<f64>, Vector3<f64>) {
    let local = bx.pose.rot.transpose() * (p - bx.pose.trans);
    let h = &bx.half;
    let clamped = Vector3::new(local.x.clamp(-h.x, h.x), local.y.clamp(-h.y, h.y), local.z.clamp(-h.z, h.z));
    let outside = local - clamped;
    let (d, surface, n_local) = if outside.norm_squared() > 0.0 {
        let d = outside.norm();
        (d, clamped, outside / d)
    } else {
        // Inside: the nearest face.
        let gaps = [h.x - local.x.abs(), h.y - local.y.abs(), h.z - local.z.abs()];
        let k = (0..3).min_by(|&i, &j| gaps[i].total_cmp(&gaps[j])).unwrap_or(0);
        let mut n = Vector3::zeros();
        n[k] = if local[k] >= 0.0 { 1.0 } else { -1.0 };
        let mut s = local;
        s[k] = n[k] * h[k];
        (-gaps[k], s, n)
    };
    (d, bx.pose.act_point(&surface), bx.pose.rot * n_local)
}

/// Signed distance between a capsule (A) and a box (B), with witness points. The box's
/// signed distance is convex along the capsule's axis; its minimum is found by golden-section
/// search to 1e-5 of the axis length.
pub fn capsule_box(c: &Capsule, bx: &Cuboid) -> Separation {
    let at = |t: f64| c.a + (c.b - c.a) * t;
    let f = |t: f64| point_box(&at(t), bx).0;
    const INV_PHI: f64 = 0.618_033_988_749_894_8;
    let (mut lo, mut hi) = (0.0f64, 1.0f64);
    let mut x1 = hi - INV_PHI * (hi - lo);
    let mut x2 = lo + INV_PHI * (hi - lo);
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..24 {
        if f1 <= f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - INV_PHI * (hi - lo);
            f1 = f(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + INV_PHI * (hi - lo);
            f2 = f(x2);
        }
    }
    // The ends too (the minimum of a convex function on [0, 1] may sit on one).
    let mut t = 0.5 * (lo + hi);
    let mut best = f(t);
    for e in [0.0, 1.0] {
        let fe = f(e);
        if fe < best {
            best = fe;
            t = e;
        }
    }
    let p = at(t);
    let (d, on_b, n) = point_box(&p, bx);
    Separation { distance: d - c.radius, on_a: p - n * c.radius, on_b, normal: n }
}

/// A volume of the robot, fixed in one of its bodies.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyVolume {
    /// The body (joint index; 0 = the fixed root).
    pub body: JointIndex,
    /// The URDF link it comes from.
    pub link: String,
    /// The volume in the body's frame.
    pub shape: Shape,
}

/// A capsule or a box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    /// A capsule.
    Capsule(Capsule),
    /// A box.
    Cuboid(Cuboid),
}

impl Shape {
    /// The capsule that contains this shape (a box: around its longest axis).
    pub fn bounding_capsule(&self) -> Capsule {
        match self {
            Shape::Capsule(c) => *c,
            Shape::Cuboid(b) => {
                let h = b.half;
                let k = (0..3).max_by(|&i, &j| h[i].total_cmp(&h[j])).unwrap_or(2);
                let (i, j) = ((k + 1) % 3, (k + 2) % 3);
                let mut axis = Vector3::zeros();
                axis[k] = h[k];
                Capsule { a: b.pose.act_point(&(-axis)), b: b.pose.act_point(&axis), radius: h[i].hypot(h[j]) }
            }
        }
    }
}

/// The collision volumes of `model`'s links, from the URDF it was built from, each in its
/// body's frame: boxes stay boxes, cylinders become the capsules that contain them (the same
/// radius, the axis over the cylinder's length), spheres are capsules of zero length. Links
/// whose geometry is a mesh (or degenerate) are returned by name instead.
pub fn collision_volumes(model: &Model, urdf: &urdf_rs::Robot) -> (Vec<BodyVolume>, Vec<String>) {
    use urdf_rs::Geometry as G;
    let (mut out, mut skipped) = (Vec::new(), Vec::new());
    for f in model.frames.iter().filter(|f| f.kind == FrameKind::Link) {
        let Some(link) = urdf.links.iter().find(|l| l.name == f.name) else { continue };
        for c in &link.collision {
            let x = f.placement.mul(&Se3::from_xyz_rpy(c.origin.xyz.0, c.origin.rpy.0));
            let ok = |v: f64| v.is_finite() && v > 0.0;
            let shape = match &c.geometry {
                G::Box { size } if size.0.iter().all(|s| ok(*s)) => {
                    Shape::Cuboid(Cuboid { pose: x, half: Vector3::new(size[0], size[1], size[2]) * 0.5 })
                }
                G::Cylinder { radius, length } | G::Capsule { radius, length } if ok(*radius) && ok(*length) => {
                    let h = Vector3::new(0.0, 0.0, 0.5 * length);
                    Shape::Capsule(Capsule { a: x.act_point(&(-h)), b: x.act_point(&h), radius: *radius })
                }
                G::Sphere { radius } if ok(*radius) => Shape::Capsule(Capsule { a: x.trans, b: x.trans, radius: *radius }),
                _ => {
                    skipped.push(link.name.clone());
                    continue;
                }
            };
            out.push(BodyVolume { body: f.parent, link: link.name.clone(), shape });
        }
    }
    (out, skipped)
}

/// The seated user's size: a standard adult by default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UserSize {
    /// Standing height, m (typical 1.5–1.95; 1.75: a 50th-percentile adult man).
    pub stature_m: f64,
    /// Girth: scales every limb's radius (1 = standard; 1.3 for a heavy build).
    pub girth: f64,
}

impl Default for UserSize {
    fn default() -> Self {
        UserSize { stature_m: 1.75, girth: 1.0 }
    }
}

/// Number of capsules of [`SeatedUser`].
pub const USER_PARTS: usize = 15;

/// The body of a person sitting in the seat, as capsules in the seat frame U (x forward,
/// z up, origin at the seat's centre on its surface; the backrest at x = −0.225 m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SeatedUser {
    /// Names of the parts, in `parts`' order.
    pub names: [&'static str; USER_PARTS],
    /// The parts in U.
    pub parts: [Capsule; USER_PARTS],
}

/// The standard adult's parts in U (stature 1.75 m): `(name, a, b, radius)`. From seated
/// anthropometry of a 50th-percentile man (sitting height 0.91 m, shoulder height 0.60 m,
/// elbow rest 0.24 m, buttock–knee 0.60 m, thigh clearance 0.16 m, knee height 0.55 m above the
/// footrest, chest depth 0.26 m, shoulder breadth 0.46 m, hip breadth 0.37 m [DIN 33402-2]),
/// the hands resting on the thighs.
const STANDARD_ADULT: [(&str, [f64; 3], [f64; 3], f64); USER_PARTS] = [
    ("head", [-0.10, 0.0, 0.80], [-0.10, 0.0, 0.80], 0.11),
    ("neck", [-0.11, 0.0, 0.56], [-0.10, 0.0, 0.72], 0.06),
    ("torso_right", [-0.11, -0.07, 0.16], [-0.11, -0.07, 0.50], 0.13),
    ("torso_left", [-0.11, 0.07, 0.16], [-0.11, 0.07, 0.50], 0.13),
    ("shoulders", [-0.11, -0.17, 0.54], [-0.11, 0.17, 0.54], 0.07),
    ("upper_arm_right", [-0.11, -0.21, 0.54], [-0.08, -0.23, 0.27], 0.05),
    ("upper_arm_left", [-0.11, 0.21, 0.54], [-0.08, 0.23, 0.27], 0.05),
    ("forearm_right", [-0.08, -0.23, 0.27], [0.18, -0.15, 0.22], 0.045),
    ("forearm_left", [-0.08, 0.23, 0.27], [0.18, 0.15, 0.22], 0.045),
    ("thigh_right", [-0.12, -0.09, 0.09], [0.30, -0.10, 0.09], 0.075),
    ("thigh_left", [-0.12, 0.09, 0.09], [0.30, 0.10, 0.09], 0.075),
    ("shin_right", [0.30, -0.10, 0.07], [0.34, -0.10, -0.38], 0.05),
    ("shin_left", [0.30, 0.10, 0.07], [0.34, 0.10, -0.38], 0.05),
    ("foot_right", [0.32, -0.10, -0.42], [0.50, -0.11, -0.42], 0.045),
    ("foot_left", [0.32, 0.10, -0.42], [0.50, 0.11, -0.42], 0.045),
];

/// Position of the backrest in U along x, m (a taller person is scaled about it: the buttocks
/// stay against the backrest).
const BACKREST_X: f64 = -0.225;

impl SeatedUser {
    /// The user of `size`: the standard adult's positions scaled by `stature_m / 1.75` about
    /// the backrest, radii by that and by `girth`. Errors name the bad value.
    pub fn new(size: &UserSize) -> Result<SeatedUser> {
        let ok = |v: f64, lo: f64, hi: f64| v.is_finite() && (lo..=hi).contains(&v);
        if !ok(size.stature_m, 0.9, 2.3) {
            return Err(ModelError::Parameter { name: "stature_m".into(), what: format!("{} m: expected 0.9–2.3 m", size.stature_m) });
        }
        if !ok(size.girth, 0.5, 2.5) {
            return Err(ModelError::Parameter { name: "girth".into(), what: format!("{}: expected 0.5–2.5", size.girth) });
        }
        let s = size.stature_m / 1.75;
        let place = |p: [f64; 3]| Vector3::new(BACKREST_X + s * (p[0] - BACKREST_X), s * p[1], s * p[2]);
        let mut names = [""; USER_PARTS];
        let mut parts = [Capsule { a: Vector3::zeros(), b: Vector3::zeros(), radius: 0.0 }; USER_PARTS];
        for (k, (n, a, b, r)) in STANDARD_ADULT.iter().enumerate() {
            names[k] = n;
            parts[k] = Capsule { a: place(*a), b: place(*b), radius: r * s * size.girth };
        }
        Ok(SeatedUser { names, parts })
    }

    /// The parts moved by `x` (e.g. the seat frame's pose in the chair frame).
    pub fn transformed(&self, x: &Se3) -> SeatedUser {
        let mut u = *self;
        for p in u.parts.iter_mut() {
            *p = p.transformed(x);
        }
        u
    }

    /// The smallest signed distance from `c` to the body, with its witness points and the
    /// part's index.
    pub fn distance(&self, c: &Capsule) -> (usize, Separation) {
        let mut best = (0, capsule_capsule(c, &self.parts[0]));
        for (k, p) in self.parts.iter().enumerate().skip(1) {
            let s = capsule_capsule(c, p);
            if s.distance < best.1.distance {
                best = (k, s);
            }
        }
        best
    }
}
