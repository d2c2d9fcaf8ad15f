//! Protection of the person in the chair, and of the chair, from the arm: distances from every
//! arm volume to the seated user's body and to the chair's own volumes, a repulsive barrier in
//! torque that keeps every part of the arm outside a margin, and a barrier on the hand's
//! target that slows a command toward the body to zero before the margin.
//!
//! The volumes are the URDF's collision primitives (cylinders as the capsules containing
//! them, the hand's box as its bounding capsule), the body is [`SeatedUser`] in the seat frame;
//! their signed distances and witness points come from [`edan_model::body`].
//!
//! The torque barrier is the reactive, torque-based collision avoidance of DLR's
//! torque-controlled arms [Dietrich et al. 2012, "Reactive whole-body control: dynamic mobile
//! manipulation using a large number of actuated degrees of freedom"; De Santis et al. 2007]:
//! for each arm volume whose distance `d` to an obstacle is inside the zone `[m, m + ι)` beyond
//! its margin `m`, a force along the witness normal `n`,
//! `F = (F_m (m + ι − d)/ι + D max(0, −ṅd)) n`, is mapped to the joints as `J_pᵀ F` at the
//! volume's axis point. The repulsion reaches `F_m` at the margin (more than the hand's
//! impedance can push while its target is kept outside the zone) and its damping takes the
//! approach speed out, so a part driven toward the body by the rest of the arm stops before
//! the margin. The hand's target never enters the zone: its approach per tick is limited to
//! `γ (d − (m + ι)) dt` along the witness normal, a discrete control barrier, and a command
//! away from the body always passes.

use edan_model::body::{Capsule, SeatedUser, Separation, Shape, USER_PARTS, UserSize, capsule_box, capsule_capsule, point_box};
use edan_model::{Data, FrameIndex, JointIndex, JointKind, Model, Se3};
use nalgebra::Vector3;
use serde::Deserialize;

/// The protection's margins and gains.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ProtectionConfig {
    /// Whether the body model and the arm barrier run. `false` keeps only the paper's check
    /// (Sec. IV-C): the chair stops when the hand's horizontal distance to the seat point falls
    /// below `safety.user_distance_min` (recordings made before the body model replay so).
    pub enabled: bool,
    /// Smallest distance any part of the arm may come to the user's body, m (typical 0.03–0.1).
    pub user_margin: f64,
    /// Smallest distance any part of the arm may come to the chair's own volumes, m.
    pub chair_margin: f64,
    /// Width of the zone beyond the user margin in which the barrier acts, m (typical 0.03–0.1):
    /// the hand's target stops at `user_margin + influence`.
    pub influence: f64,
    /// Width of the zone beyond the chair margin, m (the arm's first links pass within a few
    /// centimetres of the chair at its mount).
    pub chair_influence: f64,
    /// Repulsive force at the margin, N (typical 100–300: above what the hand's impedance
    /// pushes, `k_trans` times the target lead).
    pub force_at_margin: f64,
    /// Damping of the approach speed inside a zone, N·s/m (typical 50–200).
    pub damping: f64,
    /// Barrier rate of the hand's target, 1/s (typical 2–10).
    pub gamma: f64,
    /// The seated user's standing height, m (1.75: a 50th-percentile adult man).
    pub user_stature_m: f64,
    /// The user's girth factor (1 standard, up to 2.5).
    pub user_girth: f64,
}

impl Default for ProtectionConfig {
    fn default() -> Self {
        ProtectionConfig {
            enabled: true,
            user_margin: 0.05,
            chair_margin: 0.002,
            influence: 0.05,
            chair_influence: 0.005,
            force_at_margin: 200.0,
            damping: 150.0,
            gamma: 5.0,
            user_stature_m: 1.75,
            user_girth: 1.0,
        }
    }
}

impl ProtectionConfig {
    /// The user's size.
    pub fn user_size(&self) -> UserSize {
        UserSize { stature_m: self.user_stature_m, girth: self.user_girth }
    }
}

/// How far beyond its stop distance the hand's clearance is computed exactly, m: beyond it
/// the barrier's allowance (γ h dt) exceeds any step of the target, and a lower bound serves.
const TARGET_RANGE: f64 = 0.2;

/// One arm volume's nearest obstacle.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Proximity {
    /// The arm volume (index into [`Protection::volumes`]).
    pub volume: usize,
    /// The obstacle: a user part (index into [`SeatedUser::parts`]) or a chair volume.
    pub obstacle: usize,
    /// Distance, witness points (A on the arm) and normal, in C.
    pub sep: Separation,
}

/// What a tick's distance checks found.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProtectionOutput {
    /// The arm's nearest approach to the user's body.
    pub user: Proximity,
    /// The hand's (the end-effector body's) nearest approach to the user's body.
    pub hand_user: Proximity,
    /// The arm's nearest approach to the chair's volumes (exact inside the chair's zone;
    /// beyond it, a lower bound).
    pub chair: Proximity,
    /// Repulsive joint torque this tick, N·m.
    pub tau: [f64; 8],
    /// Number of arm volumes inside a zone this tick (0: the barrier is idle).
    pub active: u32,
    /// The hand's target was held back this tick.
    pub target_limited: bool,
}

fn far() -> Proximity {
    let z = Vector3::zeros();
    Proximity { volume: 0, obstacle: 0, sep: Separation { distance: f64::INFINITY, on_a: z, on_b: z, normal: Vector3::z() } }
}

/// An arm volume, as the capsule the checks use.
#[derive(Clone, Debug, PartialEq)]
pub struct ArmVolume {
    /// The arm body carrying it.
    pub body: JointIndex,
    /// The URDF link.
    pub link: String,
    /// The capsule in the body's frame.
    pub capsule: Capsule,
    /// Whether it is checked against the chair (not when no joint can change that distance).
    pub chair_checked: bool,
}

/// The protection law: its volumes, built once; per tick [`Self::update`] and
/// [`Self::limit_target`].
#[derive(Clone, Debug)]
pub struct Protection {
    /// Configuration.
    pub cfg: ProtectionConfig,
    /// The arm's volumes.
    pub volumes: Vec<ArmVolume>,
    /// The end-effector body's volumes in the end-effector frame (the target barrier).
    hand_in_ee: Vec<Capsule>,
    /// The user's body in C.
    pub user: SeatedUser,
    /// The chair's volumes in C (the root body's boxes and capsules, the seat's own
    /// keep-out box excepted).
    pub chair: Vec<Shape>,
    /// Bounding spheres of the chair's volumes (centre, radius).
    chair_spheres: Vec<(Vector3<f64>, f64)>,
    /// Bounding spheres of the user's parts (centre, radius).
    user_spheres: [(Vector3<f64>, f64); USER_PARTS],
    ee_body: JointIndex,
    /// The last target checked and its clearance (the next tick starts from it).
    last_target: Option<(Se3, f64)>,
    /// Output of the last update.
    pub out: ProtectionOutput,
}

/// Why the protection cannot be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum ProtectionError {
    /// An arm body has no primitive collision volume.
    #[error("arm body of joint '{joint}' has no box, cylinder, capsule or sphere collision geometry: the distance checks cannot see it")]
    NoVolume {
        /// The joint whose body it is.
        joint: String,
    },
    /// The user's size is out of range.
    #[error("control.protection: {0}")]
    User(String),
}

impl Protection {
    /// The protection of `model` (an arm on a fixed root at C: body 0 is the chair), whose seat
    /// frame is `x_seat_in_chair` and whose end-effector frame is `ee`.
    pub fn new(
        model: &Model,
        cfg: ProtectionConfig,
        x_seat_in_chair: &Se3,
        seat_link: &str,
        ee: FrameIndex,
    ) -> Result<Protection, ProtectionError> {
        let user = SeatedUser::new(&cfg.user_size()).map_err(|e| ProtectionError::User(e.to_string()))?.transformed(x_seat_in_chair);
        let mut volumes = Vec::new();
        for v in model.collision.iter().filter(|v| v.body != 0) {
            let capsule = v.shape.bounding_capsule();
            // A volume on the first body whose axis lies on that body's joint axis keeps its
            // distance to the chair whatever the joints do (the shoulder's base at its mount).
            let j = &model.joints[v.body];
            let on_axis = |p: &Vector3<f64>| p.cross(&j.axis).norm() < 1e-9;
            let invariant = j.parent == 0 && on_axis(&capsule.a) && on_axis(&capsule.b);
            volumes.push(ArmVolume { body: v.body, link: v.link.clone(), capsule, chair_checked: !invariant });
        }
        for i in 1..model.joints.len() {
            if !volumes.iter().any(|v| v.body == i) {
                return Err(ProtectionError::NoVolume { joint: model.joints[i].name.clone() });
            }
        }
        let chair: Vec<Shape> = model.collision.iter().filter(|v| v.body == 0 && v.link != seat_link).map(|v| v.shape).collect();
        let chair_spheres = chair
            .iter()
            .map(|s| match s {
                Shape::Capsule(c) => (0.5 * (c.a + c.b), 0.5 * (c.b - c.a).norm() + c.radius),
                Shape::Cuboid(b) => (b.pose.trans, b.half.norm()),
            })
            .collect();
        let user_spheres = user.parts.map(|p| (0.5 * (p.a + p.b), 0.5 * (p.b - p.a).norm() + p.radius));
        let ee_frame = &model.frames[ee];
        let ee_body = ee_frame.parent;
        let ee_in_body_inv = ee_frame.placement.inverse();
        let hand_in_ee = volumes.iter().filter(|v| v.body == ee_body).map(|v| v.capsule.transformed(&ee_in_body_inv)).collect();
        Ok(Protection {
            cfg,
            volumes,
            hand_in_ee,
            user,
            chair,
            chair_spheres,
            user_spheres,
            ee_body,
            last_target: None,
            out: ProtectionOutput { user: far(), hand_user: far(), chair: far(), tau: [0.0; 8], active: 0, target_limited: false },
        })
    }

    fn chair_sep(c: &Capsule, s: &Shape) -> Separation {
        match s {
            Shape::Capsule(o) => capsule_capsule(c, o),
            Shape::Cuboid(b) => capsule_box(c, b),
        }
    }

    /// The nearest user part and chair volume of capsule `c` (in C), each evaluated exactly
    /// only where its bounding-sphere lower bound is below both the best so far and the cut
    /// (`user_cut`, `chair_cut`); one whose every bound is at or beyond its cut comes back
    /// `far()` with that bound as its distance (a lower bound, never an underestimate).
    fn nearest(&self, c: &Capsule, check_chair: bool, user_cut: f64, chair_cut: f64) -> (Proximity, Proximity) {
        let (mid, half) = (0.5 * (c.a + c.b), 0.5 * (c.b - c.a).norm() + c.radius);
        let mut user = far();
        let mut user_lb = f64::INFINITY;
        for (k, p) in self.user.parts.iter().enumerate() {
            let (pm, pr) = self.user_spheres[k];
            let lb = (mid - pm).norm() - half - pr;
            if lb >= user.sep.distance.min(user_cut) {
                user_lb = user_lb.min(lb);
                continue;
            }
            let s = capsule_capsule(c, p);
            if s.distance < user.sep.distance {
                user = Proximity { volume: 0, obstacle: k, sep: s };
            }
        }
        if !user.sep.distance.is_finite() {
            user.sep.distance = user_lb;
        }
        let mut chair = far();
        if check_chair {
            let mut chair_lb = f64::INFINITY;
            for (k, o) in self.chair.iter().enumerate() {
                // A box's bound: its distance from the capsule's bounding sphere (tight for the
                // large chair box); a capsule's: the two bounding spheres.
                let lb = match o {
                    Shape::Cuboid(b) => point_box(&mid, b).0 - half,
                    Shape::Capsule(_) => {
                        let (oc, or) = self.chair_spheres[k];
                        (mid - oc).norm() - half - or
                    }
                };
                if lb >= chair.sep.distance.min(chair_cut) {
                    chair_lb = chair_lb.min(lb);
                    continue;
                }
                let s = Self::chair_sep(c, o);
                if s.distance < chair.sep.distance {
                    chair = Proximity { volume: 0, obstacle: k, sep: s };
                }
            }
            if !chair.sep.distance.is_finite() {
                chair.sep.distance = chair_lb;
            }
        }
        (user, chair)
    }

    /// One tick at joint velocities `dq`, with `data` holding `model`'s forward kinematics at
    /// the measured `q`: the distances, and the repulsive torque in `out.tau`.
    pub fn update(&mut self, model: &Model, data: &Data, dq: &[f64]) {
        let c = self.cfg;
        self.out.tau = [0.0; 8];
        self.out.active = 0;
        self.out.target_limited = false;
        if !c.enabled {
            return;
        }
        let (mut best_user, mut best_hand, mut best_chair) = (far(), far(), far());
        for vi in 0..self.volumes.len() {
            let v = &self.volumes[vi];
            let cap = v.capsule.transformed(&data.o_mi[v.body]);
            // Exact where it matters: inside a zone (the barrier), below the best so far (the
            // reported distances), and always for the hand (the chair stop's barrier can bind
            // far from the body at the chair's top speed).
            let zone = c.user_margin + c.influence;
            let user_cut = if v.body == self.ee_body { f64::INFINITY } else { zone.max(best_user.sep.distance) };
            let chair_cut = c.chair_margin + c.chair_influence;
            let (mut u, mut ch) = self.nearest(&cap, v.chair_checked, user_cut, chair_cut);
            u.volume = vi;
            ch.volume = vi;
            if u.sep.distance < best_user.sep.distance {
                best_user = u;
            }
            if v.body == self.ee_body && u.sep.distance < best_hand.sep.distance {
                best_hand = u;
            }
            if ch.sep.distance < best_chair.sep.distance {
                best_chair = ch;
            }
            for (p, margin, zone) in [(u, c.user_margin, c.influence), (ch, c.chair_margin, c.chair_influence)] {
                let d = p.sep.distance;
                if !(d < margin + zone) {
                    continue;
                }
                // The force acts at the axis point behind the witness (on the line of action).
                let n = p.sep.normal;
                let x = p.sep.on_a + n * v.capsule.radius;
                let vn = n.dot(&point_velocity(model, data, v.body, &x, dq));
                let f = c.force_at_margin * (margin + zone - d) / zone + c.damping * (-vn).max(0.0);
                add_point_torque(model, data, v.body, &x, &(n * f), &mut self.out.tau);
                self.out.active += 1;
            }
        }
        self.out.user = best_user;
        self.out.hand_user = best_hand;
        self.out.chair = best_chair;
    }

    /// The hand's nearest approach (user or chair, whichever is tighter against its stop
    /// distance) with the end-effector at `x_ee` (in C): `(distance − stop, normal)`.
    fn hand_clearance(&self, x_ee: &Se3) -> (f64, Vector3<f64>) {
        let c = self.cfg;
        let mut best = (f64::INFINITY, Vector3::z());
        for h in &self.hand_in_ee {
            let cap = h.transformed(x_ee);
            let (u, ch) =
                self.nearest(&cap, true, c.user_margin + c.influence + TARGET_RANGE, c.chair_margin + c.chair_influence + TARGET_RANGE);
            for (p, stop) in [(u, c.user_margin + c.influence), (ch, c.chair_margin + c.chair_influence)] {
                if p.sep.distance - stop < best.0 {
                    best = (p.sep.distance - stop, p.sep.normal);
                }
            }
        }
        // Beyond TARGET_RANGE the search reports bounds, not distances (an obstacle beyond
        // its cut is skipped on its bounding sphere): a clearance saturated there is exact
        // below it and continuous, so the barrier sees no jump when an obstacle crosses the cut
        // (measured: a 1.4 cm step read as 2.2 cm less clearance at 0.23 m and froze the target).
        (best.0.min(TARGET_RANGE), best.1)
    }

    /// The control barrier on the hand's target: the step from `old` to `new` (poses of the
    /// end-effector target in C) may bring the hand's volumes closer to the body or the
    /// chair only by `γ · clearance · dt`, where the clearance is the distance beyond the stop
    /// distance (margin plus zone); a step away always passes. Returns whether it limited.
    pub fn limit_target(&mut self, old: &Se3, new: &mut Se3, dt: f64) -> bool {
        if !self.cfg.enabled || self.hand_in_ee.is_empty() {
            return false;
        }
        let h_old = match self.last_target {
            Some((x, h)) if x == *old => h,
            _ => self.hand_clearance(old).0,
        };
        // Outside the stop distance the clearance may shrink by γ h dt per tick (it then
        // never reaches zero); inside it (the hand was brought there by the rest of the
        // arm or by a start inside) it may not shrink at all.
        let floor = if h_old > 0.0 { h_old * (1.0 - (self.cfg.gamma * dt).min(1.0)) } else { h_old };
        let mut limited = false;
        let mut h_new = f64::NAN;
        let proposed = *new;
        for _ in 0..3 {
            let (h, n) = self.hand_clearance(new);
            if h >= floor - 1e-12 {
                h_new = h;
                break;
            }
            // Back along the normal by the shortfall (the distance's gradient).
            new.trans += n * (floor - h);
            limited = true;
        }
        if limited {
            h_new = self.hand_clearance(new).0;
            if h_new < floor - 1e-6 {
                // Still closer than allowed (the nearest pair changed along the way, or a
                // rotation brought it in): the longest part of the straight step from the
                // old target toward the proposed one that keeps the clearance, by bisection
                // (the old target keeps it: `floor <= h_old`). Not the old target itself:
                // a proposal that stays a step ahead (a task's fixture leads the hand) would
                // then be refused every tick and the target would never move again.
                let at = |t: f64| Se3::new(if t >= 1.0 { proposed.rot } else { old.rot }, old.trans + (proposed.trans - old.trans) * t);
                let (mut lo, mut hi) = (0.0, 1.0);
                for _ in 0..12 {
                    let mid = 0.5 * (lo + hi);
                    if self.hand_clearance(&at(mid)).0 >= floor - 1e-12 {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                *new = at(lo);
                h_new = if lo > 0.0 { self.hand_clearance(new).0 } else { h_old };
            }
        }
        // The next tick's old target is this one (unless something else moves it).
        self.last_target = Some((*new, h_new));
        self.out.target_limited |= limited;
        limited
    }
}

/// Velocity of the point `x` (in C) fixed on body `i`: Σ over its ancestors of
/// `(R_j a_j) × (x − o_j) q̇_j` (revolute) or `R_j a_j q̇_j` (prismatic).
pub fn point_velocity(model: &Model, data: &Data, i: JointIndex, x: &Vector3<f64>, dq: &[f64]) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    let mut j = i;
    while j != 0 {
        let o = &data.o_mi[j];
        let axis = o.rot * model.joints[j].axis;
        v += match model.joints[j].kind {
            JointKind::Revolute => axis.cross(&(x - o.trans)),
            JointKind::Prismatic => axis,
        } * dq[j - 1];
        j = model.joints[j].parent;
    }
    v
}

/// `τ += J_xᵀ f` for the force `f` (in C) at the point `x` fixed on body `i`.
pub fn add_point_torque(model: &Model, data: &Data, i: JointIndex, x: &Vector3<f64>, f: &Vector3<f64>, tau: &mut [f64]) {
    let mut j = i;
    while j != 0 {
        let o = &data.o_mi[j];
        let axis = o.rot * model.joints[j].axis;
        tau[j - 1] += match model.joints[j].kind {
            JointKind::Revolute => axis.cross(&(x - o.trans)),
            JointKind::Prismatic => axis,
        }
        .dot(f);
        j = model.joints[j].parent;
    }
}
