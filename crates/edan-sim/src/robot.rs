//! The robot as a Rapier multibody, built from the same URDF and the same body structure
//! as edan-model: one rigid body per edan-model body (fixed joints merged, with their
//! inertia and colliders), one multibody joint per movable joint. Body frames are the joint
//! frames, so edan-model's inertias apply unchanged. Joint torques go in as equal and
//! opposite body torques on each joint's two bodies (Rapier has no joint-torque input).

use crate::convert::{pose, v3, x_to};
use crate::error::{Result, SimError};
use edan_model::{FrameKind, Model, Se3};
use nalgebra::Vector3;
use rapier3d_f64::prelude::*;

/// Collision groups: the floor, the robot's wheels (which alone touch the floor), the rest
/// of the robot, and the world (walls, door).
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
}

/// Handles of the robot in the physics world.
#[derive(Clone, Debug)]
pub struct RobotBodies {
    /// The body structure (edan-model) the multibody follows.
    pub model: Model,
    /// Rigid body per edan-model body (index 0 = the root link's body).
    pub bodies: Vec<RigidBodyHandle>,
    /// Multibody joint per movable joint (index 0 unused).
    pub joints: Vec<Option<MultibodyJointHandle>>,
    /// Joint axes in the child body frame (= edan-model's joint axis).
    pub axes: Vec<Vector3<f64>>,
    /// The planar root joint, if any.
    pub root_joint: Option<MultibodyJointHandle>,
}

/// How to build.
#[derive(Clone, Debug)]
pub struct RobotSpec {
    /// Fixed root (arm on a bench) or a dynamic root (the chair).
    pub fixed_root: bool,
    /// With a dynamic root: attach it to the floor by a planar joint (x, y, yaw free; the
    /// wheel–floor forces then come from the tyre model, not from Rapier contacts).
    pub planar_root: bool,
    /// Pose of the root link in the world.
    pub root_pose: Se3,
    /// Scale of the drive wheels' collision radius (effective rolling radius / nominal).
    pub drive_wheel_radius_scale: f64,
    /// Names of links whose colliders touch the floor.
    pub wheel_links: Vec<String>,
    /// Names of drive-wheel links (their radius is scaled).
    pub drive_wheel_links: Vec<String>,
    /// Tyre–floor friction coefficient.
    pub tyre_friction: f64,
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

/// Build the robot into `world`.
pub fn build_robot(world: &mut PhysicsWorld, model: Model, urdf: &urdf_rs::Robot, spec: &RobotSpec) -> Result<RobotBodies> {
    let nb = model.joints.len();
    // Body poses at q = 0, from edan-model's kinematics.
    let mut data = edan_model::Data::new(&model);
    edan_model::forward_kinematics(&model, &mut data, &vec![0.0; model.nv()]);
    let body_pose = |i: usize| -> Se3 { if i == 0 { spec.root_pose } else { spec.root_pose.mul(&data.o_mi[i]) } };
    let mut bodies = Vec::with_capacity(nb);
    for i in 0..nb {
        let inertia = &model.inertias[i];
        let builder = if i == 0 && spec.fixed_root { RigidBodyBuilder::fixed() } else { RigidBodyBuilder::dynamic() };
        let mut builder = builder.pose(pose(&body_pose(i))).can_sleep(false);
        if i > 0 || !spec.fixed_root {
            let mp = if inertia.mass > 0.0 {
                let ic = inertia.i_com();
                let m = rapier3d_f64::glamx::DMat3::from_cols_array(&[
                    ic[(0, 0)],
                    ic[(1, 0)],
                    ic[(2, 0)],
                    ic[(0, 1)],
                    ic[(1, 1)],
                    ic[(2, 1)],
                    ic[(0, 2)],
                    ic[(1, 2)],
                    ic[(2, 2)],
                ]);
                MassProperties::with_inertia_matrix(v3(&inertia.com()), inertia.mass, m)
            } else {
                // Massless bodies (none in EDAN's URDF) get a token mass so the solver stays regular.
                MassProperties::new(Vector::ZERO, 1e-6, Vector::splat(1e-9))
            };
            builder = builder.additional_mass_properties(mp);
        }
        let mut rb = builder.build();
        rb.set_allow_fast_rotation(true);
        bodies.push(world.bodies.insert(rb));
    }
    // Colliders of every link, on the body that carries the link.
    for f in model.frames.iter().filter(|f| f.kind == FrameKind::Link) {
        let link = urdf.links.iter().find(|l| l.name == f.name).expect("edan-model frames come from the same URDF");
        let is_wheel = spec.wheel_links.iter().any(|w| w == &f.name);
        let scale = if spec.drive_wheel_links.iter().any(|w| w == &f.name) { spec.drive_wheel_radius_scale } else { 1.0 };
        for c in &link.collision {
            let (mut shape, align) = shape_of(&link.name, &c.geometry, scale)?;
            if is_wheel {
                // A tyre touches the floor in a narrow patch; a full-width rigid cylinder
                // would scrub (resist yaw) across its whole width. Keep the radius, narrow the
                // contact to 1 cm.
                if let urdf_rs::Geometry::Cylinder { radius, .. } = &c.geometry {
                    shape = SharedShape::cylinder(0.005, radius * scale);
                }
            }
            let x_coll_in_link = Se3::from_xyz_rpy(c.origin.xyz.0, c.origin.rpy.0).mul(&align);
            let x = f.placement.mul(&x_coll_in_link);
            let (member, filter) = if is_wheel && !spec.planar_root {
                (groups::WHEELS, groups::FLOOR | groups::WORLD)
            } else if is_wheel {
                (groups::WHEELS, groups::WORLD)
            } else {
                (groups::ROBOT, groups::WORLD)
            };
            let col = ColliderBuilder::new(shape)
                .position(pose(&x))
                .density(0.0)
                .friction(if is_wheel { spec.tyre_friction } else { 0.5 })
                .friction_combine_rule(if is_wheel { CoefficientCombineRule::Min } else { CoefficientCombineRule::Average })
                .collision_groups(InteractionGroups::new(member, filter, InteractionTestMode::And))
                .build();
            world.colliders.insert_with_parent(col, bodies[f.parent], &mut world.bodies);
        }
    }
    // Multibody joints. A planar root: a fixed ground body and a joint free in x, y and yaw
    // (coordinates: world x, y and θ of the root link).
    let mut root_joint = None;
    if !spec.fixed_root && spec.planar_root {
        let ground = world.bodies.insert(RigidBodyBuilder::fixed());
        let gj = GenericJointBuilder::new(JointAxesMask::LIN_Z | JointAxesMask::ANG_X | JointAxesMask::ANG_Y).build();
        root_joint = world.multibody_joints.insert(ground, bodies[0], gj, true);
    }
    let mut joints = vec![None; nb];
    let mut axes = vec![Vector3::z(); nb];
    for i in 1..nb {
        let j = &model.joints[i];
        let align = x_to(&j.axis);
        let frame1 = Se3::new(j.placement.rot * align, j.placement.trans);
        let frame2 = Se3::new(align, Vector3::zeros());
        let gj =
            GenericJointBuilder::new(JointAxesMask::LOCKED_REVOLUTE_AXES).local_frame1(pose(&frame1)).local_frame2(pose(&frame2)).build();
        let h = world
            .multibody_joints
            .insert(bodies[j.parent], bodies[i], gj, true)
            .ok_or_else(|| SimError::Geometry { link: j.name.clone(), what: "Rapier refused the multibody joint".into() })?;
        joints[i] = Some(h);
        axes[i] = j.axis;
    }
    // Rapier's multibodies damp every DoF by 0.1 and collide with themselves by default;
    // EDAN's damping is set by the caller, and its links are not checked against each other.
    if let Some(h) = root_joint.as_ref().or_else(|| joints.iter().flatten().next()) {
        if let Some((mb, _)) = world.multibody_joints.get_mut(*h) {
            mb.damping_mut().fill(0.0);
            mb.set_self_contacts_enabled(false);
        }
    }
    Ok(RobotBodies { model, bodies, joints, axes, root_joint })
}

impl RobotBodies {
    /// Joint angle and rate of movable joint `i` (edan-model index).
    pub fn joint_state(&self, world: &PhysicsWorld, i: usize) -> (f64, f64) {
        let Some(h) = self.joints[i] else { return (0.0, 0.0) };
        match world.multibody_joints.get(h) {
            Some((mb, link_id)) => {
                let link = mb.link(link_id).expect("link of its own handle");
                (link.joint().coords()[3], mb.joint_velocity(link)[0])
            }
            None => (0.0, 0.0),
        }
    }

    /// Put the planar root at `xi = (x, y, θ)` and the joints at `q` (edan-model order, one
    /// per movable joint), at rest.
    pub fn set_state(&self, world: &mut PhysicsWorld, xi: [f64; 3], q: &[f64]) {
        if let Some(rj) = self.root_joint {
            if let Some((mb, id)) = world.multibody_joints.get_mut(rj) {
                let mut disp = vec![0.0; mb.ndofs()];
                if let Some(link) = mb.link(id) {
                    let c = link.joint().coords();
                    let a = link.assembly_id();
                    disp[a] = xi[0] - c[0];
                    disp[a + 1] = xi[1] - c[1];
                    disp[a + 2] = xi[2] - c[5];
                }
                mb.apply_displacements(&disp);
            }
        }
        self.set_configuration(world, q);
    }

    /// Planar root state: (x, y, θ) and (ẋ, ẏ, θ̇) in the floor frame.
    pub fn root_state(&self, world: &PhysicsWorld) -> ([f64; 3], [f64; 3]) {
        let Some(rj) = self.root_joint else { return ([0.0; 3], [0.0; 3]) };
        let Some((mb, id)) = world.multibody_joints.get(rj) else { return ([0.0; 3], [0.0; 3]) };
        let Some(link) = mb.link(id) else { return ([0.0; 3], [0.0; 3]) };
        let c = link.joint().coords();
        let v = mb.joint_velocity(link);
        ([c[0], c[1], c[5]], [v[0], v[1], v[2]])
    }

    /// Put the joints at `q` (edan-model order, one per movable joint) at rest.
    pub fn set_configuration(&self, world: &mut PhysicsWorld, q: &[f64]) {
        let Some(first) = self.joints.iter().flatten().next().copied() else { return };
        let first = self.root_joint.unwrap_or(first);
        let links: Vec<(usize, usize)> = (1..self.joints.len())
            .filter_map(|i| self.joints[i].and_then(|h| world.multibody_joints.get(h)).map(|(_, id)| (i, id)))
            .collect();
        let Some((mb, _)) = world.multibody_joints.get_mut(first) else { return };
        let mut disp = vec![0.0; mb.ndofs()];
        for (i, link_id) in links {
            if let Some(link) = mb.link(link_id) {
                disp[link.assembly_id()] = q[i - 1] - link.joint().coords()[3];
            }
        }
        mb.apply_displacements(&disp);
        mb.generalized_velocity_mut().fill(0.0);
        mb.forward_kinematics(&world.bodies, false);
        mb.update_rigid_bodies(&mut world.bodies, false);
    }

    /// Apply joint torques `tau` (edan-model order) as equal and opposite body torques about
    /// each joint's world axis. Call after resetting the bodies' forces for the step.
    pub fn apply_joint_torques(&self, world: &mut PhysicsWorld, tau: &[f64]) {
        for i in 1..self.joints.len() {
            let t = tau[i - 1];
            if t == 0.0 {
                continue;
            }
            let child = self.bodies[i];
            let parent = self.bodies[self.model.joints[i].parent];
            let axis_w = world.bodies[child].rotation() * v3(&self.axes[i]);
            world.bodies[child].add_torque(axis_w * t, true);
            if world.bodies[parent].is_dynamic() {
                world.bodies[parent].add_torque(-axis_w * t, true);
            }
        }
    }

    /// Engage (`on`) or release the brakes of movable joints `joints` (edan-model indices): a
    /// braked joint has a velocity motor at zero speed with a holding torque far above the
    /// joint's torque limit.
    pub fn set_brakes(&self, world: &mut PhysicsWorld, joints: &[usize], on: bool) {
        let links: Vec<(usize, f64)> = joints
            .iter()
            .filter_map(|&i| {
                let lim = self.model.joints[i].effort_limit;
                let hold = if lim.is_finite() { 10.0 * lim } else { 1e4 };
                self.joints[i].and_then(|h| world.multibody_joints.get(h)).map(|(_, id)| (id, hold))
            })
            .collect();
        let Some(mb) = self.multibody_mut(world) else { return };
        for (id, hold) in links {
            if let Some(link) = mb.link_mut(id) {
                if on {
                    link.joint.data.set_motor_velocity(JointAxis::AngX, 0.0, 1e6);
                    link.joint.data.set_motor_max_force(JointAxis::AngX, hold);
                } else {
                    // Remove the motor entirely (a zero-force motor still enters the solver).
                    link.joint.data.set_motor_velocity(JointAxis::AngX, 0.0, 0.0);
                    link.joint.data.set_motor_max_force(JointAxis::AngX, 0.0);
                    link.joint.data.motor_axes.remove(JointAxesMask::ANG_X);
                }
            }
        }
    }

    /// Clear user forces and torques on every robot body (Rapier keeps them until reset,
    /// and `reset_forces` does not clear torques).
    pub fn reset_forces(&self, world: &mut PhysicsWorld) {
        for h in &self.bodies {
            let b = &mut world.bodies[*h];
            b.reset_forces(false);
            b.reset_torques(false);
        }
    }

    /// The multibody (for damping and friction settings).
    pub fn multibody_mut<'a>(&self, world: &'a mut PhysicsWorld) -> Option<&'a mut Multibody> {
        let h = self.root_joint.as_ref().or_else(|| self.joints.iter().flatten().next())?;
        world.multibody_joints.get_mut(*h).map(|(mb, _)| mb)
    }

    /// Multibody DoF index of movable joint `i`.
    pub fn dof_index(&self, world: &PhysicsWorld, i: usize) -> Option<usize> {
        let (mb, id) = world.multibody_joints.get(self.joints[i]?)?;
        mb.link(id).map(|l| l.assembly_id())
    }
}
