//! The robot in the world: its articulated dynamics are edan-model's, integrated by
//! [`crate::dynamics::RobotDynamics`]; in Rapier it is a set of kinematic bodies, one per
//! edan-model body (fixed joints merged), carrying the URDF's collision primitives and
//! placed by forward kinematics after every step. Rapier finds their contacts with the
//! world (the narrow phase) and casts the camera's rays against them; it solves none of
//! their contacts (their solver groups are empty): the contact forces are
//! [`crate::contact`]'s, applied to both sides.

use crate::convert::pose;
use crate::dynamics::RobotDynamics;
use crate::error::{Result, SimError};
use edan_model::{FrameKind, Model, Se3};
use nalgebra::Vector3;
use rapier3d_f64::prelude::*;

/// Collision groups: the floor, the robot's wheels, the rest of the robot, and the world
/// (walls, door).
pub mod groups {
    use rapier3d_f64::prelude::Group;
    /// The floor.
    pub const FLOOR: Group = Group::GROUP_1;
    /// Wheels and caster wheels.
    pub const WHEELS: Group = Group::GROUP_2;
    /// Robot bodies other than wheels.
    pub const ROBOT: Group = Group::GROUP_3;
    /// Walls, door frame, door leaf and handle.
    pub const WORLD: Group = Group::GROUP_4;
    /// The arm's bodies (also `ROBOT`).
    pub const ARM: Group = Group::GROUP_5;
    /// The chair's own volumes the arm can hit (also `ROBOT`).
    pub const CHAIR: Group = Group::GROUP_6;
    /// The person in the seat.
    pub const BODY: Group = Group::GROUP_7;
}

/// A collider's `user_data`: the robot body it belongs to (`body + 1`, 0 for the world) in
/// the low 32 bits, its contact material in the next 32.
pub fn collider_tag(body: Option<usize>, material: u32) -> u128 {
    (body.map_or(0, |b| b as u128 + 1)) | ((material as u128) << 32)
}

/// The robot body of a collider's tag (`None`: a world collider).
pub fn tag_body(tag: u128) -> Option<usize> {
    let b = (tag & 0xffff_ffff) as usize;
    if b == 0 { None } else { Some(b - 1) }
}

/// The contact material of a collider's tag.
pub fn tag_material(tag: u128) -> u32 {
    ((tag >> 32) & 0xffff_ffff) as u32
}

/// The robot: its dynamics and its bodies in the physics world.
#[derive(Clone, Debug)]
pub struct RobotBodies {
    /// The body structure (edan-model; a planar root for the chair: coordinates world x, y,
    /// θ of C first).
    pub model: Model,
    /// The articulated dynamics and the state.
    pub dynamics: RobotDynamics,
    /// Kinematic Rapier body per edan-model body (index 0 = the universe: the fixed chair
    /// of a fixed root, the floor frame of a planar one).
    pub bodies: Vec<RigidBodyHandle>,
    /// Pose of edan-model's universe in the world (the chair's pose for a fixed root).
    pub root_pose: Se3,
    /// The arm's collision shapes: (body, pose in the body, shape), for the ground truth's
    /// distances.
    pub arm_volumes: Vec<(usize, Se3, SharedShape)>,
}

/// How to build.
#[derive(Clone, Debug)]
pub struct RobotSpec {
    /// Pose of edan-model's universe in the world (identity for a planar root).
    pub root_pose: Se3,
    /// Scale of the drive wheels' collision radius (effective rolling radius / nominal).
    pub drive_wheel_radius_scale: f64,
    /// Names of wheel links (their colliders are in the `WHEELS` group).
    pub wheel_links: Vec<String>,
    /// Names of drive-wheel links (their radius is scaled).
    pub drive_wheel_links: Vec<String>,
    /// Contact material of every robot link, by link name; `default_material` otherwise.
    pub materials: Vec<(String, u32)>,
    /// Material of links not named in `materials`.
    pub default_material: u32,
    /// The arm's links: they collide with the world, with `chair_links` and with the person
    /// in the seat.
    pub arm_links: Vec<String>,
    /// The chair's links the arm collides with (the seat's keep-out volume is not one).
    pub chair_links: Vec<String>,
}

fn shape_of(link: &str, g: &urdf_rs::Geometry, radius_scale: f64) -> Result<(SharedShape, Se3)> {
    use urdf_rs::Geometry as G;
    // URDF cylinders and capsules are along z; Rapier's along y: rotate +90° about x.
    let z_from_y = Se3::from_xyz_rpy([0.0; 3], [std::f64::consts::FRAC_PI_2, 0.0, 0.0]);
    let ok = |x: f64| x.is_finite() && x > 0.0;
    match g {
        G::Box { size } => {
            if !size.0.iter().all(|s| ok(*s)) {
                return Err(SimError::Geometry { link: link.into(), what: format!("box size {:?} must be positive", size.0) });
            }
            Ok((SharedShape::cuboid(0.5 * size[0], 0.5 * size[1], 0.5 * size[2]), Se3::identity()))
        }
        G::Cylinder { radius, length } if ok(*radius) && ok(*length) => {
            Ok((SharedShape::cylinder(0.5 * length, radius * radius_scale), z_from_y))
        }
        G::Capsule { radius, length } if ok(*radius) && ok(*length) => Ok((SharedShape::capsule_y(0.5 * length, *radius), z_from_y)),
        G::Sphere { radius } if ok(*radius) => Ok((SharedShape::ball(*radius), Se3::identity())),
        G::Cylinder { .. } | G::Capsule { .. } | G::Sphere { .. } => {
            Err(SimError::Geometry { link: link.into(), what: "radius and length must be positive".into() })
        }
        G::Mesh { filename, .. } => Err(SimError::Geometry {
            link: link.into(),
            what: format!("mesh '{filename}' is not supported: the simulator uses primitive collision shapes"),
        }),
    }
}

/// Build the robot into `world`, at `q = 0`.
pub fn build_robot(world: &mut PhysicsWorld, model: Model, urdf: &urdf_rs::Robot, spec: &RobotSpec) -> Result<RobotBodies> {
    let nb = model.joints.len();
    let dynamics = RobotDynamics::new(model.clone());
    let mut d0 = edan_model::Data::new(&model);
    edan_model::forward_kinematics(&model, &mut d0, &vec![0.0; model.nv()]);
    let mut bodies = Vec::with_capacity(nb);
    let mut volumes = Vec::new();
    for i in 0..nb {
        let b = if i == 0 { RigidBodyBuilder::fixed() } else { RigidBodyBuilder::kinematic_position_based() };
        let x = if i == 0 { spec.root_pose } else { spec.root_pose.mul(&d0.o_mi[i]) };
        bodies.push(world.bodies.insert(b.pose(pose(&x)).can_sleep(false).build()));
    }
    for f in model.frames.iter().filter(|f| f.kind == FrameKind::Link) {
        let link = urdf.links.iter().find(|l| l.name == f.name).expect("edan-model frames come from the same URDF");
        let is_wheel = spec.wheel_links.iter().any(|w| w == &f.name);
        let scale = if spec.drive_wheel_links.iter().any(|w| w == &f.name) { spec.drive_wheel_radius_scale } else { 1.0 };
        let material = spec.materials.iter().find(|(n, _)| n == &f.name).map_or(spec.default_material, |(_, m)| *m);
        for c in &link.collision {
            let (shape, align) = shape_of(&link.name, &c.geometry, scale)?;
            let x_coll_in_link = Se3::from_xyz_rpy(c.origin.xyz.0, c.origin.rpy.0).mul(&align);
            let x = f.placement.mul(&x_coll_in_link);
            let named = |l: &Vec<String>| l.iter().any(|n| n == &f.name);
            let (member, filter) = if is_wheel {
                (groups::WHEELS, groups::WORLD)
            } else if named(&spec.arm_links) {
                (groups::ROBOT | groups::ARM, groups::WORLD | groups::CHAIR | groups::BODY)
            } else if named(&spec.chair_links) {
                (groups::ROBOT | groups::CHAIR, groups::WORLD | groups::ARM)
            } else {
                (groups::ROBOT, groups::WORLD)
            };
            if named(&spec.arm_links) {
                volumes.push((f.parent, x, shape.clone()));
            }
            let col = ColliderBuilder::new(shape)
                .position(pose(&x))
                .density(0.0)
                .collision_groups(InteractionGroups::new(member, filter, InteractionTestMode::And))
                .solver_groups(InteractionGroups::new(Group::NONE, Group::NONE, InteractionTestMode::And))
                .active_collision_types(ActiveCollisionTypes::all())
                .user_data(collider_tag(Some(f.parent), material))
                .build();
            world.colliders.insert_with_parent(col, bodies[f.parent], &mut world.bodies);
        }
    }
    Ok(RobotBodies { model, dynamics, bodies, root_pose: spec.root_pose, arm_volumes: volumes })
}

impl RobotBodies {
    /// Joint angle and rate of movable joint `i` (edan-model index).
    pub fn joint_state(&self, i: usize) -> (f64, f64) {
        if i == 0 || i > self.dynamics.q.len() {
            return (0.0, 0.0);
        }
        (self.dynamics.q[i - 1], self.dynamics.v[i - 1])
    }

    /// Whether the model has a planar root (coordinates 0..3 are x, y, θ).
    pub fn planar(&self) -> bool {
        self.model.joints.get(3).is_some_and(|j| j.name == "root_theta")
    }

    /// Put the planar root at `xi = (x, y, θ)` and the joints at `q` (edan-model order, one
    /// per DoF; a planar root's three entries are replaced by `xi`), at rest.
    pub fn set_state(&mut self, world: &mut PhysicsWorld, xi: [f64; 3], q: &[f64]) {
        let n = self.dynamics.q.len();
        for k in 0..n.min(q.len()) {
            self.dynamics.q[k] = q[k];
        }
        if self.planar() {
            for k in 0..3 {
                self.dynamics.q[k] = xi[k];
            }
        }
        self.dynamics.v.fill(0.0);
        self.sync(world);
    }

    /// Planar root state: (x, y, θ) and (ẋ, ẏ, θ̇) in the floor frame.
    pub fn root_state(&self) -> ([f64; 3], [f64; 3]) {
        if !self.planar() {
            return ([0.0; 3], [0.0; 3]);
        }
        let (q, v) = (&self.dynamics.q, &self.dynamics.v);
        ([q[0], q[1], q[2]], [v[0], v[1], v[2]])
    }

    /// Put the joints at `q` (edan-model order, one per DoF) at rest.
    pub fn set_configuration(&mut self, world: &mut PhysicsWorld, q: &[f64]) {
        let xi = self.root_state().0;
        let mut full = q.to_vec();
        if self.planar() && full.len() >= 3 {
            full[..3].copy_from_slice(&xi);
        }
        self.set_state(world, xi, &full);
    }

    /// Forward kinematics at the current state, and every kinematic body placed there.
    pub fn sync(&mut self, world: &mut PhysicsWorld) {
        self.dynamics.update_kinematics();
        for i in 1..self.bodies.len() {
            let x = self.root_pose.mul(&self.dynamics.data.o_mi[i]);
            if let Some(b) = world.bodies.get_mut(self.bodies[i]) {
                b.set_position(pose(&x), true);
            }
        }
    }

    /// World pose of body `i` (from the last [`Self::sync`]).
    pub fn body_pose(&self, i: usize) -> Se3 {
        if i == 0 { self.root_pose } else { self.root_pose.mul(&self.dynamics.data.o_mi[i]) }
    }

    /// Add joint torques `tau` (edan-model order) to this step's generalized forces.
    pub fn apply_joint_torques(&mut self, tau: &[f64]) {
        for (t, a) in self.dynamics.tau.iter_mut().zip(tau) {
            *t += a;
        }
    }

    /// Add the world force `f` at world point `p` on body `i` (Jᵀ f).
    pub fn apply_point_force(&mut self, i: usize, p: &Vector3<f64>, f: &Vector3<f64>) {
        if i == 0 || i >= self.bodies.len() {
            return;
        }
        // Into edan-model's universe frame (the identity for a planar root).
        let inv = self.root_pose.inverse();
        let (pm, fm) = (inv.act_point(p), inv.rot * f);
        self.dynamics.add_point_force(i, &pm, &fm);
    }

    /// Add the world torque `m` (a couple) on body `i`.
    pub fn apply_body_torque(&mut self, i: usize, m: &Vector3<f64>) {
        if i == 0 || i >= self.bodies.len() {
            return;
        }
        let inv = self.root_pose.inverse();
        self.dynamics.add_body_torque(i, &(inv.rot * m));
    }

    /// World angular velocity of body `i`.
    pub fn angular_velocity(&self, i: usize) -> Vector3<f64> {
        if i == 0 {
            return Vector3::zeros();
        }
        self.root_pose.rot * self.dynamics.angular_velocity(i)
    }

    /// World velocity of the world point `p` on body `i`.
    pub fn point_velocity(&self, i: usize, p: &Vector3<f64>) -> Vector3<f64> {
        if i == 0 {
            return Vector3::zeros();
        }
        let inv = self.root_pose.inverse();
        self.root_pose.rot * self.dynamics.point_velocity(i, &inv.act_point(p))
    }

    /// Engage (`on`) or release the brakes of movable joints `joints` (edan-model indices): a
    /// braked joint is held at zero velocity by a torque up to ten times its torque limit.
    pub fn set_brakes(&mut self, joints: &[usize], on: bool) {
        for &i in joints {
            if i == 0 || i > self.dynamics.brake.len() {
                continue;
            }
            let lim = self.model.joints[i].effort_limit;
            let hold = if lim.is_finite() { 10.0 * lim } else { 1e4 };
            self.dynamics.brake[i - 1] = if on { hold } else { 0.0 };
        }
    }

    /// Clear this step's generalized forces.
    pub fn reset_forces(&mut self) {
        self.dynamics.tau.fill(0.0);
    }

    /// The robot body that Rapier body `h` stands for.
    pub fn body_index(&self, h: RigidBodyHandle) -> Option<usize> {
        self.bodies.iter().position(|b| *b == h)
    }
}
