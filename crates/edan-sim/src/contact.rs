//! Compliant contact between the robot and the world.
//!
//! Rapier's narrow phase finds the contact points (its manifolds between the robot's
//! kinematic colliders and the world's); the force at each point is computed here and
//! applied to both sides (the robot through its bodies' Jacobians, the world body through
//! Rapier as an external force):
//!
//! - normal, Hunt–Crossley: `F_n = k δ (1 + c δ̇)`, `F_n ≥ 0`, with penetration `δ` and its
//!   rate `δ̇`; it is zero at first touch and its dissipation grows with the penetration, so an
//!   impact at speed `v` keeps a coefficient of restitution `e ≈ 1 − ⅔ c v` [Hunt & Crossley
//!   1975; Marhefka & Orin 1999];
//! - friction, regularized Coulomb: `F_t = −μ F_n tanh(|v_t| / v_s) v_t / |v_t|`.
//!
//! Each collider has a material; a pair's stiffness is the two in series, its dissipation
//! the mean, its friction the smaller. A manifold (one contact patch) shares its stiffness
//! among its penetrating points, so a face contact is as stiff as an edge contact of the same
//! depth. The world side feels the force of this step in the
//! next Rapier step (the world is stepped before the robot): equal and opposite impulses one
//! period apart.

use crate::robot::{RobotBodies, tag_body, tag_material};
use crate::scene::{ContactConfig, Material};
use rapier3d_f64::prelude::*;

/// Contact materials, the index stored in a collider's tag.
pub mod material {
    /// Walls and door frame.
    pub const WALL: u32 = 0;
    /// Door leaf.
    pub const DOOR: u32 = 1;
    /// Door lever.
    pub const LEVER: u32 = 2;
    /// Chair frame, seat and upholstery.
    pub const CHAIR: u32 = 3;
    /// Arm links.
    pub const ARM: u32 = 4;
    /// The hand's pads.
    pub const HAND: u32 = 5;
    /// Tyres.
    pub const TYRE: u32 = 6;
    /// The seated person.
    pub const USER: u32 = 7;
    /// Number of materials.
    pub const COUNT: usize = 8;
}

/// What a step's contacts add up to (force magnitudes, N).
#[derive(Clone, Copy, Debug, Default)]
pub struct ContactSummary {
    /// Every robot–world contact, wheels included.
    pub robot_world: f64,
    /// Robot–door, leaf and lever (a part of `robot_world`).
    pub door: f64,
    /// Hand–door (a part of `door`).
    pub hand_door: f64,
    /// Largest single contact point force of the step.
    pub peak_point: f64,
    /// Deepest penetration of the step, m.
    pub max_penetration: f64,
    /// The hand's colliders overlap the lever's.
    pub hand_lever_overlap: bool,
    /// Arm–user contact (any arm body and the person in the seat).
    pub arm_user: f64,
    /// Arm–chair contact (the arm and the chair's own volumes).
    pub arm_chair: f64,
}

fn m_penetrating(pair: &ContactPair) -> bool {
    pair.manifolds().iter().any(|m| m.points.iter().any(|p| p.dist < 0.0))
}

/// The contact model and its per-step buffers.
#[derive(Clone, Debug)]
pub struct Contacts {
    mats: [Material; material::COUNT],
    slip_velocity: f64,
    /// Forces on world bodies to apply in the next world step: (body, force, world point).
    pub world_forces: Vec<(RigidBodyHandle, Vector, Vector)>,
    /// The last step's summary.
    pub summary: ContactSummary,
}

/// Who is who for the summary and for the grasp.
#[derive(Clone, Copy, Debug)]
pub struct Parties {
    /// The door leaf.
    pub leaf: Option<RigidBodyHandle>,
    /// The lever.
    pub lever: Option<RigidBodyHandle>,
    /// The robot body carrying the hand.
    pub hand: usize,
    /// The lever is in the hand (held, or just released and not yet out of the open
    /// fingers).
    pub lever_in_hand: bool,
    /// The share of a lever in the hand that bears on the palm's pads rather than on the
    /// closed fingers' hold: 0 while the hand holds it (their contact is the hold's), rising
    /// to 1 as the fingers open, 1 once they are (the lever not yet out of the hand).
    pub palm_share: f64,
    /// The stiffness of the hand's pads and wrist against a lever in the hand, N/m (the
    /// hold's own, `grasp.stiffness`): the hold's push on the lever carries on through the
    /// palm where the hold left it, instead of the lever passing into the palm until it has
    /// left the hand, or meeting the rigid hand box at once.
    pub palm_stiffness: f64,
}

impl Contacts {
    /// From the scene's contact table.
    pub fn new(c: &ContactConfig) -> Contacts {
        let mut mats = [c.wall; material::COUNT]; // WALL
        mats[material::DOOR as usize] = c.door;
        mats[material::LEVER as usize] = c.lever;
        mats[material::CHAIR as usize] = c.chair;
        mats[material::ARM as usize] = c.arm;
        mats[material::HAND as usize] = c.hand;
        mats[material::TYRE as usize] = c.tyre;
        mats[material::USER as usize] = c.user;
        Contacts { mats, slip_velocity: c.slip_velocity, world_forces: Vec::with_capacity(64), summary: ContactSummary::default() }
    }

    fn pair(&self, a: u32, b: u32) -> (f64, f64, f64) {
        let (ma, mb) = (&self.mats[(a as usize).min(material::COUNT - 1)], &self.mats[(b as usize).min(material::COUNT - 1)]);
        let k = ma.stiffness * mb.stiffness / (ma.stiffness + mb.stiffness);
        (k, 0.5 * (ma.dissipation + mb.dissipation), ma.friction.min(mb.friction))
    }

    /// The force on side 2 of a contact point at penetration `depth` whose side 2 moves at `dv`
    /// relative to side 1, with the normal `n` from 1 toward 2: Hunt–Crossley normal force
    /// and regularized Coulomb friction (`None` when the normal force vanishes).
    fn point_force(&self, (k, c, mu): (f64, f64, f64), depth: f64, dv: Vector, n: Vector) -> Option<Vector> {
        let approach = -dv.dot(n); // penetration rate
        let fn_ = (k * depth * (1.0 + c * approach)).max(0.0);
        if fn_ == 0.0 {
            return None;
        }
        let vt = dv - n * dv.dot(n);
        let s = vt.length();
        let ft = if s > 1e-12 { vt * (-mu * fn_ * (s / self.slip_velocity).tanh() / s) } else { Vector::ZERO };
        Some(n * fn_ + ft)
    }

    /// The forces of the current contact manifolds: added to the robot's generalized forces,
    /// queued for the world bodies.
    pub fn compute(&mut self, world: &PhysicsWorld, robot: &mut RobotBodies, who: Parties) {
        self.world_forces.clear();
        let mut sum = ContactSummary::default();
        for pair in world.narrow_phase.contact_pairs() {
            let (Some(c1), Some(c2)) = (world.colliders.get(pair.collider1), world.colliders.get(pair.collider2)) else {
                continue;
            };
            let (b1, b2) = (tag_body(c1.user_data), tag_body(c2.user_data));
            // The arm against the chair or the person in it (the collision groups admit no
            // other robot–robot pair).
            if let (Some(r1), Some(r2)) = (b1, b2) {
                if r1 != r2 {
                    self.self_contact(pair, robot, (r1, c1), (r2, c2), &mut sum);
                }
                continue;
            }
            // One side robot, the other world (world–world contacts are Rapier's own).
            let (rb, rc, wc, flip) = match (b1, b2) {
                (Some(b), None) => (b, c1, c2, false),
                (None, Some(b)) => (b, c2, c1, true),
                _ => continue,
            };
            let world_body = wc.parent();
            if rb == who.hand && world_body.is_some() && world_body == who.lever {
                if m_penetrating(pair) {
                    sum.hand_lever_overlap = true;
                }
                if who.lever_in_hand && who.palm_share <= 0.0 {
                    continue;
                }
            }
            let (k, c, mu) = self.pair(tag_material(rc.user_data), tag_material(wc.user_data));
            // Released, still in the opened fingers: the lever bears on the palm's pads at
            // the hold's compliance, so that the force the hold had in compression (the hand
            // pushing a door through its lever, a closer pushing the lever back) goes on
            // through the palm continuously; the overlap the hold's compliance left would be a
            // snap at the pads' own stiffness against the hand's rigid box.
            let in_fingers = rb == who.hand && world_body.is_some() && world_body == who.lever && who.lever_in_hand;
            let k = if in_fingers { who.palm_stiffness * who.palm_share.min(1.0) } else { k };
            let wb = world_body.and_then(|h| world.bodies.get(h));
            let (p1, p2) = (c1.position(), c2.position());
            for m in pair.manifolds() {
                // Normal from collider 1 toward collider 2, in the world.
                let n12 = p1.rotation * m.local_n1;
                // Orient: `n` points from the robot into the world body.
                let n = if flip { -n12 } else { n12 };
                // The manifold is one contact patch: its stiffness is shared by its
                // penetrating points (a face contact reported as 4 points is not 4 springs).
                let n_pen = m.points.iter().filter(|p| p.dist < 0.0).count();
                if n_pen == 0 {
                    continue;
                }
                let k = k / n_pen as f64;
                for pt in &m.points {
                    if pt.dist >= 0.0 {
                        continue;
                    }
                    let depth = -pt.dist;
                    let x1 = *p1 * pt.local_p1;
                    let x2 = *p2 * pt.local_p2;
                    let x = 0.5 * (x1 + x2);
                    let xn = nalgebra::Vector3::new(x.x, x.y, x.z);
                    let vr = robot.point_velocity(rb, &xn);
                    let vw = wb.map_or(Vector::ZERO, |b| b.velocity_at_point(x));
                    // Velocity of the world side relative to the robot side.
                    let dv = vw - Vector::new(vr.x, vr.y, vr.z);
                    // Force on the world body; the robot feels the opposite.
                    let Some(f_w) = self.point_force((k, c, mu), depth, dv, n) else { continue };
                    robot.apply_point_force(rb, &xn, &nalgebra::Vector3::new(-f_w.x, -f_w.y, -f_w.z));
                    if let Some(h) = world_body {
                        if world.bodies.get(h).is_some_and(|b| b.is_dynamic()) {
                            self.world_forces.push((h, f_w, x));
                        }
                    }
                    let mag = f_w.length();
                    sum.robot_world += mag;
                    sum.peak_point = sum.peak_point.max(mag);
                    sum.max_penetration = sum.max_penetration.max(depth);
                    // The door is its leaf and its lever.
                    let on_door = world_body.is_some() && (world_body == who.leaf || world_body == who.lever);
                    if on_door {
                        sum.door += mag;
                        if rb == who.hand {
                            sum.hand_door += mag;
                        }
                    }
                }
            }
        }
        self.summary = sum;
    }

    /// A contact between two robot bodies (the arm and the chair or the seated person): the
    /// same law, applied to both through their Jacobians.
    fn self_contact(
        &self,
        pair: &ContactPair,
        robot: &mut RobotBodies,
        (r1, c1): (usize, &Collider),
        (r2, c2): (usize, &Collider),
        sum: &mut ContactSummary,
    ) {
        let (m1, m2) = (tag_material(c1.user_data), tag_material(c2.user_data));
        let (k, c, mu) = self.pair(m1, m2);
        let (p1, p2) = (c1.position(), c2.position());
        for m in pair.manifolds() {
            let n = p1.rotation * m.local_n1; // from 1 toward 2
            let n_pen = m.points.iter().filter(|p| p.dist < 0.0).count();
            if n_pen == 0 {
                continue;
            }
            let k = k / n_pen as f64;
            for pt in m.points.iter().filter(|p| p.dist < 0.0) {
                let depth = -pt.dist;
                let x = 0.5 * (*p1 * pt.local_p1 + *p2 * pt.local_p2);
                let xn = nalgebra::Vector3::new(x.x, x.y, x.z);
                let (v1, v2) = (robot.point_velocity(r1, &xn), robot.point_velocity(r2, &xn));
                let dv = crate::convert::v3(&(v2 - v1));
                // Force on body 2; body 1 feels the opposite.
                let Some(f2) = self.point_force((k, c, mu), depth, dv, n) else { continue };
                let f2n = nalgebra::Vector3::new(f2.x, f2.y, f2.z);
                robot.apply_point_force(r2, &xn, &f2n);
                robot.apply_point_force(r1, &xn, &(-f2n));
                let mag = f2.length();
                sum.peak_point = sum.peak_point.max(mag);
                sum.max_penetration = sum.max_penetration.max(depth);
                if m1 == material::USER || m2 == material::USER {
                    sum.arm_user += mag;
                } else {
                    sum.arm_chair += mag;
                }
            }
        }
    }
}
