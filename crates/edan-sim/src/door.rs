//! The door: a leaf on a hinge with friction and limits, a lever handle with a return
//! spring, a latch that holds the leaf closed until the lever passes its release angle, and
//! an optional closer. The door opens away from the side the handle is on (a push door).

use crate::contact::material;
use crate::error::Result;
use crate::robot::{collider_tag, groups};
use crate::scene::DoorConfig;
use rapier3d_f64::prelude::*;

/// Below this opening angle the latch's bolt snaps into the strike plate, rad (4 mm at the
/// free edge of a 0.95 m leaf): the leaf is then held closed. A wider catch would pull the
/// leaf shut through the hinge limit in one step, an impulse that a real latch does not give.
pub const CLOSED_ANGLE: f64 = 0.004;

/// Half the lever's square section, m (a 24 mm lever).
pub const LEVER_HALF_WIDTH: f64 = 0.012;

/// Handles and state of the door.
#[derive(Clone, Debug)]
pub struct Door {
    /// Parameters.
    pub cfg: DoorConfig,
    /// The fixed frame body at the hinge.
    pub frame: RigidBodyHandle,
    /// The leaf.
    pub leaf: RigidBodyHandle,
    /// The lever handle.
    pub handle: RigidBodyHandle,
    /// Hinge joint.
    pub hinge: ImpulseJointHandle,
    /// Handle joint.
    pub handle_joint: ImpulseJointHandle,
    /// Latch engaged (the leaf is held closed).
    pub latched: bool,
    /// Leaf yaw when closed, rad.
    yaw0: f64,
    /// Grip point on the lever in the handle body frame.
    pub grip_in_handle: Vector,
    /// Torques this model added to the handle and the leaf at the last step (taken back
    /// before adding the new ones, so that other users' forces on these bodies survive).
    applied: [Vector; 2],
}

fn yaw(q: &Rotation) -> f64 {
    let x = *q * Vector::X;
    x.y.atan2(x.x)
}

impl Door {
    /// Build the door into the world, closed and latched.
    pub fn build(world: &mut PhysicsWorld, d: &DoorConfig) -> Result<Door> {
        let n = d.along[0].hypot(d.along[1]);
        let a = Vector::new(d.along[0] / n, d.along[1] / n, 0.0);
        let yaw0 = a.y.atan2(a.x);
        let rot = Rotation::from_rotation_z(yaw0);
        let clear = 0.01;
        let hinge_pt = Vector::new(d.hinge[0], d.hinge[1], 0.0);
        // Same orientation as the closed leaf: the hinge angle (and its limits) is measured
        // between the two joint frames.
        let frame = world.bodies.insert(RigidBodyBuilder::fixed().pose(Pose::from_parts(hinge_pt, rot)));
        let leaf_center = hinge_pt + a * (0.5 * d.width) + Vector::Z * (clear + 0.5 * d.height);
        let izz = d.mass * d.width * d.width / 12.0;
        let leaf = world.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(leaf_center, rot))
                .additional_mass_properties(MassProperties::new(
                    Vector::ZERO,
                    d.mass,
                    Vector::new(
                        d.mass * (d.thickness.powi(2) + d.height.powi(2)) / 12.0,
                        d.mass * (d.width.powi(2) + d.height.powi(2)) / 12.0,
                        izz,
                    ),
                ))
                .can_sleep(false),
        );
        let world_groups = InteractionGroups::new(groups::WORLD, groups::ROBOT | groups::WHEELS, InteractionTestMode::And);
        world.colliders.insert_with_parent(
            ColliderBuilder::cuboid(0.5 * d.width, 0.5 * d.thickness, 0.5 * d.height)
                .density(0.0)
                .collision_groups(world_groups)
                .user_data(collider_tag(None, material::DOOR))
                .build(),
            leaf,
            &mut world.bodies,
        );
        let hinge_local = Vector::new(-0.5 * d.width, 0.0, -(clear + 0.5 * d.height));
        let hinge_joint = RevoluteJointBuilder::new(Vector::Z)
            .local_anchor1(Vector::ZERO)
            .local_anchor2(hinge_local)
            .limits([0.0, 0.0])
            // Dry friction: a stiff zero-velocity motor whose torque saturates at the friction.
            .motor_velocity(0.0, 1e3)
            .motor_max_force(d.hinge_friction)
            .build();
        let hinge = world.impulse_joints.insert(frame, leaf, hinge_joint, true);
        // The lever: pivot on the push side of the leaf, lever pointing toward the hinge.
        let side = -d.opening_sign;
        let standoff = 0.5 * d.thickness + 0.06; // lever axis 6 cm off the face, as on real doors
        let pivot_local = Vector::new(0.5 * d.width - d.handle_inset, side * standoff, d.handle_height - clear - 0.5 * d.height);
        let pivot_world = Pose::from_parts(leaf_center, rot) * pivot_local;
        let handle = world.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(Pose::from_parts(pivot_world, rot))
                .additional_mass_properties(MassProperties::new(
                    Vector::new(-0.5 * d.handle_length, 0.0, 0.0),
                    d.handle_mass,
                    Vector::new(
                        d.handle_mass * 3e-4,
                        d.handle_mass * d.handle_length.powi(2) / 12.0,
                        d.handle_mass * d.handle_length.powi(2) / 12.0,
                    ),
                ))
                .can_sleep(false),
        );
        world.colliders.insert_with_parent(
            ColliderBuilder::cuboid(0.5 * d.handle_length, LEVER_HALF_WIDTH, LEVER_HALF_WIDTH)
                .translation(Vector::new(-0.5 * d.handle_length, 0.0, 0.0))
                .density(0.0)
                .collision_groups(InteractionGroups::new(groups::WORLD, groups::ROBOT, InteractionTestMode::And))
                .user_data(collider_tag(None, material::LEVER))
                .build(),
            handle,
            &mut world.bodies,
        );
        // Pressing the lever down is a positive angle about −y of the leaf.
        let handle_joint = RevoluteJointBuilder::new(-Vector::Y)
            .local_anchor1(pivot_local)
            .local_anchor2(Vector::ZERO)
            .limits([0.0, d.handle_travel_deg.to_radians()])
            .build();
        let handle_joint = world.impulse_joints.insert(leaf, handle, handle_joint, true);
        let mut door = Door {
            cfg: d.clone(),
            frame,
            leaf,
            handle,
            hinge,
            handle_joint,
            latched: true,
            yaw0,
            grip_in_handle: Vector::new(-0.7 * d.handle_length, 0.0, 0.0),
            applied: [Vector::ZERO; 2],
        };
        door.apply_latch(world);
        Ok(door)
    }

    /// Put the leaf (with its lever) open at `angle` rad, at rest, the latch free: a door
    /// left open.
    pub fn set_open(&mut self, world: &mut PhysicsWorld, angle: f64) {
        let hinge = *world.bodies[self.frame].position();
        let now = self.angle(world);
        let turn = Pose::from_parts(Vector::ZERO, Rotation::from_rotation_z((angle - now) * self.cfg.opening_sign));
        let about = |p: Pose| Pose::from_translation(hinge.translation) * turn * Pose::from_translation(-hinge.translation) * p;
        for b in [self.leaf, self.handle] {
            let p = about(*world.bodies[b].position());
            let body = &mut world.bodies[b];
            body.set_position(p, true);
            body.set_linvel(Vector::ZERO, true);
            body.set_angvel(Vector::ZERO, true);
        }
        self.latched = false;
        self.apply_latch(world);
    }

    /// Set the hinge's dry friction, N·m (a jammed hinge: a large one).
    pub fn set_hinge_friction(&mut self, world: &mut PhysicsWorld, friction: f64) {
        if let Some(j) = world.impulse_joints.get_mut(self.hinge, true) {
            j.data.set_motor_max_force(JointAxis::AngX, friction);
        }
    }

    /// Opening angle, rad (positive in the opening direction).
    pub fn angle(&self, world: &PhysicsWorld) -> f64 {
        let y = yaw(world.bodies[self.leaf].rotation()) - self.yaw0;
        let y = (y + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        y * self.cfg.opening_sign
    }

    /// Lever angle, rad (0 at rest, positive pressed down).
    pub fn handle_angle(&self, world: &PhysicsWorld) -> f64 {
        let rl = world.bodies[self.leaf].rotation();
        let rh = world.bodies[self.handle].rotation();
        let rel = rl.inverse() * *rh;
        let x = rel * Vector::X;
        // Rotation about −y: x̂ → (cos a, 0, sin a).
        x.z.atan2(x.x)
    }

    /// The grip point on the lever in the world, m.
    pub fn grip_point(&self, world: &PhysicsWorld) -> Vector {
        *world.bodies[self.handle].position() * self.grip_in_handle
    }

    fn apply_latch(&mut self, world: &mut PhysicsWorld) {
        let lim = if self.latched {
            [0.0, 0.0]
        } else if self.cfg.opening_sign > 0.0 {
            [0.0, self.cfg.max_angle]
        } else {
            [-self.cfg.max_angle, 0.0]
        };
        if let Some(j) = world.impulse_joints.get_mut(self.hinge, true) {
            j.data.set_limits(JointAxis::AngX, lim);
        }
    }

    /// Before each physics step: latch logic, the lever's return spring and the closer.
    pub fn pre_step(&mut self, world: &mut PhysicsWorld) {
        let angle = self.angle(world);
        let lever = self.handle_angle(world);
        let release = self.cfg.latch_release_deg.to_radians();
        let was = self.latched;
        if lever >= release {
            self.latched = false; // the bolt is retracted while the lever is down
        } else if angle.abs() < CLOSED_ANGLE {
            self.latched = true; // closed with the lever up: the bolt snaps in
        }
        if was != self.latched {
            self.apply_latch(world);
        }
        // Return spring of the lever: preload plus a small rate, about the lever axis.
        let axis = *world.bodies[self.leaf].rotation() * (-Vector::Y);
        // Preload `handle_spring` plus `handle_spring_rate` per radian of travel.
        let t_spring = -(self.cfg.handle_spring + self.cfg.handle_spring_rate * lever.max(0.0));
        // Closer: strongest near closed.
        // With its hydraulic damping (about the vertical, against the leaf's swing).
        let closer = if self.cfg.closer_torque > 0.0 && angle > 0.0 {
            -self.cfg.closer_torque * (1.0 - 0.5 * (angle / self.cfg.max_angle).min(1.0)) * self.cfg.opening_sign
                - self.cfg.closer_damping * world.bodies[self.leaf].angvel().z
        } else {
            0.0
        };
        let new = [axis * t_spring, -axis * t_spring + Vector::Z * closer];
        for (k, body) in [self.handle, self.leaf].into_iter().enumerate() {
            world.bodies[body].add_torque(new[k] - self.applied[k], true);
        }
        self.applied = new;
    }
}
