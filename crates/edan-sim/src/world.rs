//! The simulated world: floor, walls, the chair with its arm on its wheels, the power
//! module, the door, the camera, and ground truth. One [`SimWorld::step`] is one control
//! period.

use crate::camera::DepthCameraSim;
use crate::contact::{Contacts, Parties, material};
use crate::convert::pose;
use crate::door::Door;
use crate::error::{Result, SimError};
use crate::power_module::PowerModule;
use crate::rng::SimRng;
use crate::robot::{RobotBodies, RobotSpec, build_robot, collider_tag, groups};
use crate::scene::Scene;
use crate::tyre::{TyreParams, Tyres};
use edan_hw::{GraspState, GroundTruth};
use edan_model::body::{Capsule, Cuboid, SeatedUser, Shape, UserSize, capsule_box, capsule_capsule};
use edan_model::{Model, Se3, edan};
use rapier3d_f64::prelude::*;

/// Armature on the caster swivel and spin DoFs, kg·m² (see [`crate::tyre`]).
pub const CASTER_ARMATURE: f64 = 0.02;

/// Indices of EDAN's joints in the simulation's body structure.
#[derive(Clone, Copy, Debug)]
pub struct JointMap {
    /// Arm joints A0..A7.
    pub arm: [usize; 8],
    /// Drive wheels (right, left).
    pub wheels: [usize; 2],
    /// Caster swivels (right, left).
    pub swivels: [usize; 2],
    /// Caster wheels (right, left).
    pub caster_wheels: [usize; 2],
}

/// The whole simulated world.
pub struct SimWorld {
    /// Rapier.
    pub world: PhysicsWorld,
    /// The robot.
    pub robot: RobotBodies,
    /// The tyre model.
    pub tyres: Tyres,
    /// Joint indices.
    pub map: JointMap,
    /// The chair's power module.
    pub power: PowerModule,
    /// The door, if the scene has one.
    pub door: Option<Door>,
    /// The scene it was built from.
    pub scene: Scene,
    /// The true robot's differences from its model, as drawn (ground truth).
    pub plant: crate::plant::Plant,
    /// Noise source.
    pub rng: SimRng,
    /// The depth camera's own noise stream (so that rendering images or not leaves every
    /// other sensor's noise unchanged).
    pub camera_rng: SimRng,
    /// Steps taken.
    pub steps: u64,
    /// Analog volts currently on the port.
    pub analog_volts: [f64; 2],
    /// Arm joint torques currently applied (after limits), N·m.
    pub arm_tau: [f64; 8],
    /// Frame index of the end-effector in `robot.model`.
    pub ee_frame: usize,
    /// The depth camera (if enabled in the scene).
    pub camera: Option<DepthCameraSim>,
    /// The hand's grasp state.
    pub grasp: GraspState,
    /// External forces (body, force, world point) applied at every step: a person pushing
    /// the hand in the following-mode experiments, or a test's probe.
    pub external_forces: Vec<(RigidBodyHandle, Vector, Vector)>,
    /// Robot–world contacts.
    pub contacts: Contacts,
    /// The hold, while the hand holds the lever: anchor in the hand body and on the lever
    /// (each in its body's frame).
    grasp_anchor: Option<(Vector, Vector)>,
    /// While the fingers close: the lever's offset from the palm's anchor when they caught it
    /// (in the hand body's frame) and the step they did.
    grasp_closing: Option<(nalgebra::Vector3<f64>, u64)>,
    /// While the fingers open: the step they began to (the hold fades over `open_time`).
    grasp_opening: Option<u64>,
    /// The force the hold puts on the hand this step, N (world).
    pub grasp_force: Vector,
    /// While holding: the hand body's orientation in the lever's frame when the fingers caught
    /// it, which the hold's rotational spring keeps (about the two axes across the lever).
    grasp_rot: Option<nalgebra::Matrix3<f64>>,
    /// The torque the hold puts on the hand this step, N·m (world).
    pub grasp_torque: nalgebra::Vector3<f64>,
    /// Its reaction on the lever, applied in the next world step (as the hold's force is).
    lever_torque: Option<(RigidBodyHandle, Vector)>,
    /// Edan-model body carrying the hand (the tcp's body).
    pub hand_body: usize,
    /// The lever is in the hand: held, or released and not yet out of the open fingers.
    pub lever_in_hand: bool,
    tau_all: Vec<f64>,
    saved: Vec<(RigidBodyHandle, Vector, Vector)>,
    /// The person in the seat: the chair's body and the parts in its frame.
    pub user: Option<(usize, SeatedUser)>,
}

/// The rotation vector (axis × angle) of the rotation matrix `m`, through the quaternion
/// (Shepperd's method): robust near the identity, where the matrix's own log takes the arccos
/// of a trace that rounding can put above 3 (NaN).
fn rotation_vector(m: &nalgebra::Matrix3<f64>) -> nalgebra::Vector3<f64> {
    nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(*m)).scaled_axis()
}

/// The person of the scene's `[user]` in the seat: capsules on the chair's body that collide
/// with the arm.
fn add_user(world: &mut PhysicsWorld, robot: &RobotBodies, scene: &Scene) -> Result<(usize, SeatedUser)> {
    let u = &scene.user;
    let seat = &robot.model.frames[robot.model.frame_id(edan::FRAME_USER)?];
    let x = seat.placement.mul(&Se3::from_xyz_rpy(u.offset, [0.0; 3]));
    let body = SeatedUser::new(&UserSize { stature_m: u.stature_m, girth: u.girth })?.transformed(&x);
    for p in &body.parts {
        let c = ColliderBuilder::new(SharedShape::capsule(crate::convert::v3(&p.a), crate::convert::v3(&p.b), p.radius))
            .density(0.0)
            .collision_groups(InteractionGroups::new(groups::BODY, groups::ARM, InteractionTestMode::And))
            .solver_groups(InteractionGroups::new(Group::NONE, Group::NONE, InteractionTestMode::And))
            .active_collision_types(ActiveCollisionTypes::all())
            .user_data(collider_tag(Some(seat.parent), material::USER))
            .build();
        world.colliders.insert_with_parent(c, robot.bodies[seat.parent], &mut world.bodies);
    }
    Ok((seat.parent, body))
}

impl SimWorld {
    /// Build from a scene file.
    pub fn from_scene_file(path: impl AsRef<std::path::Path>) -> Result<SimWorld> {
        Self::new(Scene::load(path)?)
    }

    /// Build from a validated scene.
    pub fn new(scene: Scene) -> Result<SimWorld> {
        let urdf_path = scene.urdf_path()?;
        let p = urdf_path.display().to_string();
        let urdf_err = |what: String| SimError::Urdf { path: p.clone(), what };
        let text = std::fs::read_to_string(&urdf_path).map_err(|e| urdf_err(e.to_string()))?;
        // The chair on a planar root: coordinates x, y, θ of C, then every URDF joint.
        let mut model = Model::from_urdf_str_with(&text, &edan::whole_body_options()).map_err(|e| urdf_err(e.to_string()))?;
        let urdf = urdf_rs::read_from_string(&text).map_err(|e| urdf_err(e.to_string()))?;
        let id = |n: &str| model.joint_id(n).map_err(SimError::from);
        let map = JointMap {
            arm: {
                let mut a = [0; 8];
                for (k, n) in edan::ARM_JOINTS.iter().enumerate() {
                    a[k] = id(n)?;
                }
                a
            },
            wheels: [id(edan::WHEEL_1)?, id(edan::WHEEL_2)?],
            swivels: [id(edan::CASTER_3.0)?, id(edan::CASTER_4.0)?],
            caster_wheels: [id(edan::CASTER_3.1)?, id(edan::CASTER_4.1)?],
        };
        let ee_frame = model.frame_id(edan::FRAME_EE)?;
        // The platform's nominal geometry (what the power module's electronics assume), then
        // the true robot: the plant's drawn differences from the URDF.
        let params = edan_model::platform::PlatformParams::from_model(&model)?;
        let plant = scene.plant.draw(scene.sim.seed);
        plant.apply_inertias(&mut model, &map.arm, ee_frame);
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -edan_model::urdf::STANDARD_GRAVITY);
        world.integration_parameters.dt = scene.sim.dt;
        world.integration_parameters.num_solver_iterations = scene.sim.solver_iterations;
        world.integration_parameters.num_internal_pgs_iterations = scene.sim.pgs_iterations;
        world.integration_parameters.normalized_allowed_linear_error = scene.sim.allowed_penetration;
        // Rapier by default keeps a pair's contact points while the pair's relative pose drifted
        // less than 5 cm since its last full update: the depth of a slowly closing contact then
        // stays stale until it is centimetres deep, and the compliant force jumps. Every pair
        // is updated every step.
        world.integration_parameters.contact_recycling = false;
        // Floor: its top face is z = 0.
        let floor = world.bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.05)));
        let floor_col = ColliderBuilder::cuboid(50.0, 50.0, 0.05)
            .friction(1.0)
            .collision_groups(InteractionGroups::new(groups::FLOOR, Group::NONE, InteractionTestMode::And))
            .build();
        world.colliders.insert_with_parent(floor_col, floor, &mut world.bodies);
        for w in &scene.walls {
            let b = world.bodies.insert(
                RigidBodyBuilder::fixed()
                    .pose(Pose::from_parts(Vector::new(w.center[0], w.center[1], w.center[2]), Rotation::from_rotation_z(w.yaw))),
            );
            let c = ColliderBuilder::cuboid(0.5 * w.size[0], 0.5 * w.size[1], 0.5 * w.size[2])
                .collision_groups(InteractionGroups::new(
                    groups::WORLD,
                    groups::ROBOT | groups::WHEELS | groups::WORLD,
                    InteractionTestMode::And,
                ))
                .user_data(collider_tag(None, material::WALL))
                .build();
            world.colliders.insert_with_parent(c, b, &mut world.bodies);
        }
        let s = scene.robot.start;
        // Effective masses of the tyre contact directions, from the joint-space inertia at
        // q = 0 (plus the armatures set below).
        let m_diag = {
            let mut d = edan_model::Data::new(&model);
            edan_model::crba(&model, &mut d, &vec![0.0; model.nv()]).diagonal()
        };
        let total_mass = model.total_mass();
        let hand_links = ["hand", "tcp"];
        let mut materials: Vec<(String, u32)> = Vec::new();
        for l in &urdf.links {
            let m = if ["wheel_right", "wheel_left", "caster_right_wheel", "caster_left_wheel"].contains(&l.name.as_str()) {
                material::TYRE
            } else if hand_links.contains(&l.name.as_str()) {
                material::HAND
            } else if l.name.starts_with("arm_link") || l.name == "elbow" {
                material::ARM
            } else {
                material::CHAIR
            };
            materials.push((l.name.clone(), m));
        }
        let spec = RobotSpec {
            root_pose: Se3::identity(),
            drive_wheel_radius_scale: scene.tyres.rolling_radius_scale,
            wheel_links: vec!["wheel_right".into(), "wheel_left".into(), "caster_right_wheel".into(), "caster_left_wheel".into()],
            drive_wheel_links: vec!["wheel_right".into(), "wheel_left".into()],
            materials,
            default_material: material::CHAIR,
            arm_links: urdf
                .links
                .iter()
                .filter(|l| l.name.starts_with("arm_link") || hand_links.contains(&l.name.as_str()))
                .map(|l| l.name.clone())
                .collect(),
            chair_links: vec![edan::FRAME_CHAIR.to_string()],
        };
        let mut robot = build_robot(&mut world, model, &urdf, &spec)?;
        let mut q0 = vec![0.0; robot.model.nv()];
        for k in 0..8 {
            q0[map.arm[k] - 1] = scene.robot.arm_q[k];
        }
        robot.set_state(&mut world, s, &q0);
        {
            // Joint friction (Coulomb) and viscous damping; the drive motors' rotor inertia
            // reflected through the gearbox; a small armature on the caster swivel and spin
            // keeps the explicit tyre forces stable at 1 ms with stiff slip (see `tyre`).
            let dy = &mut robot.dynamics;
            for k in 0..8 {
                dy.coulomb[map.arm[k] - 1] = scene.robot.joint_friction[k] * plant.joint_friction[k];
                dy.viscous[map.arm[k] - 1] = scene.robot.joint_viscous[k] * plant.joint_viscous[k];
            }
            for &w in &map.wheels {
                dy.coulomb[w - 1] = scene.robot.wheel_rolling_resistance;
                dy.armature[w - 1] = scene.robot.wheel_motor_inertia;
            }
            for &w in &map.swivels {
                dy.coulomb[w - 1] = scene.robot.caster_swivel_friction;
                dy.armature[w - 1] = CASTER_ARMATURE;
            }
            for &w in &map.caster_wheels {
                dy.coulomb[w - 1] = scene.robot.caster_wheel_friction;
                dy.armature[w - 1] = CASTER_ARMATURE;
            }
        }
        let r_nom = params.wheel_radius * scene.tyres.rolling_radius_scale;
        let r_eff = [r_nom * plant.wheel_radius[0], r_nom * plant.wheel_radius[1]];
        let sw = map.swivels[0] - 1;
        let cw = map.caster_wheels[0] - 1;
        let wh = map.wheels[0] - 1;
        let tyres = Tyres {
            p: TyreParams {
                mu: scene.tyres.friction,
                r_eff,
                track: params.track * plant.track,
                v_long: scene.tyres.slip_scale,
                v_lat: scene.tyres.lateral_slip_scale,
                v_caster: scene.tyres.caster_slip_scale,
                k_drive: [scene.tyres.stiffness, scene.tyres.lateral_stiffness],
                k_caster: scene.tyres.caster_stiffness,
                relaxation: scene.tyres.relaxation_length,
            },
            geom: params,
            m_eff: [
                (m_diag[wh] + scene.robot.wheel_motor_inertia) / (r_nom * r_nom),
                (m_diag[cw] + CASTER_ARMATURE) / params.casters[0].radius.powi(2),
                (m_diag[sw] + CASTER_ARMATURE) / params.casters[0].trail.powi(2),
                total_mass,
            ],
            state: Default::default(),
            mu_scale: [1.0; 4],
        };
        // The arm starts braked, as the real LWR does until it is activated.
        robot.set_brakes(&map.arm, true);
        let hand_body = robot.model.frames[ee_frame].parent;
        let door = match &scene.door {
            Some(d) => Some(Door::build(&mut world, d)?),
            None => None,
        };
        let mut pm = scene.power_module.clone();
        pm.gain_low *= plant.power_gain[0];
        pm.gain_high *= plant.power_gain[1];
        pm.accel *= plant.power_ramp[0];
        pm.decel *= plant.power_ramp[1];
        pm.turn_accel *= plant.power_ramp[2];
        pm.turn_decel *= plant.power_ramp[3];
        pm.input_map = plant.chair_map(&pm.input_map);
        let power = PowerModule::new(pm, scene.analog_port, params.wheel_radius, params.track);
        let nv = robot.model.nv();
        let rng = SimRng::new(scene.sim.seed);
        let camera_rng = SimRng::new(scene.sim.seed ^ 0x00ca_3e4a_d3b7_0001);
        let camera = if scene.camera.enabled {
            let f = robot.model.frame_id(edan::FRAME_CAMERA)?;
            let fr = &robot.model.frames[f];
            let chair = robot.model.frames[robot.model.frame_id(edan::FRAME_CHAIR)?].parent;
            if fr.parent != chair {
                return Err(SimError::Geometry { link: fr.name.clone(), what: "the camera must be fixed to the chair".into() });
            }
            Some(DepthCameraSim::new(scene.camera.clone(), fr.placement))
        } else {
            None
        };
        // The ground truth's arm–user distance takes capsules, boxes and spheres.
        if let Some((b, _, _)) =
            robot.arm_volumes.iter().find(|(_, _, s)| s.as_capsule().is_none() && s.as_cuboid().is_none() && s.as_ball().is_none())
        {
            return Err(SimError::Geometry {
                link: robot.model.joints[*b].name.clone(),
                what: "an arm body's collision geometry must be capsules, boxes or spheres (the arm–user distance of the ground truth)"
                    .into(),
            });
        }
        let user = if scene.user.present { Some(add_user(&mut world, &robot, &scene)?) } else { None };
        let neutral = scene.analog_port.reference_volts;
        let scene_contact = scene.contact;
        Ok(SimWorld {
            plant,
            world,
            tyres,
            robot,
            map,
            power,
            door,
            scene,
            rng,
            camera_rng,
            steps: 0,
            analog_volts: [neutral; 2],
            arm_tau: [0.0; 8],
            ee_frame,
            camera,
            grasp: GraspState::Open,
            external_forces: Vec::new(),
            contacts: Contacts::new(&scene_contact),
            grasp_anchor: None,
            grasp_closing: None,
            grasp_opening: None,
            grasp_force: Vector::ZERO,
            grasp_rot: None,
            grasp_torque: nalgebra::Vector3::zeros(),
            lever_torque: None,
            hand_body,
            lever_in_hand: false,
            tau_all: vec![0.0; nv],
            saved: Vec::with_capacity(64),
            user,
        })
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.scene.sim.dt
    }

    /// Angle and rate of an edan-model joint.
    pub fn joint(&self, i: usize) -> (f64, f64) {
        self.robot.joint_state(i)
    }

    /// One control period: the power module turns the port volts into wheel torques; the
    /// arm torques, the tyres, the door's spring, closer and latch act; Rapier steps the world
    /// (its narrow phase finding the robot's contacts at the robot's current pose); the
    /// contact and grasp forces of those contacts act on the robot (and on the world bodies in
    /// the next world step); edan-model integrates the robot; its bodies are placed.
    pub fn step(&mut self) {
        self.prepare();
        self.advance_world();
        self.advance_robot();
    }

    /// The first part of [`Self::step`]: the power module, joint torques, tyres, the door's
    /// own torques and this step's external and contact forces on the world bodies.
    pub fn prepare(&mut self) {
        let dt = self.scene.sim.dt;
        let rates = [self.joint(self.map.wheels[0]).1, self.joint(self.map.wheels[1]).1];
        let wheel_tau = self.power.update(self.analog_volts, rates, dt);
        self.tau_all.fill(0.0);
        for k in 0..8 {
            self.tau_all[self.map.arm[k] - 1] = self.arm_tau[k];
        }
        self.tau_all[self.map.wheels[0] - 1] = wheel_tau[0];
        self.tau_all[self.map.wheels[1] - 1] = wheel_tau[1];
        self.robot.reset_forces();
        self.robot.apply_joint_torques(&self.tau_all);
        self.tyres.apply(&mut self.robot, &self.map, wheel_tau, dt);
        // The door's own torques first (they persist on its bodies from step to step), so that
        // a force on a door body this step is taken back without taking them too.
        if let Some(d) = &mut self.door {
            d.pre_step(&mut self.world);
        }
        // External forces act for this step only: on a robot body through its Jacobian, on a
        // world body through Rapier (what it carried before is restored after the step).
        self.saved.clear();
        for (b, f, p) in &self.external_forces {
            if let Some(i) = self.robot.body_index(*b) {
                self.robot.apply_point_force(i, &nalgebra::Vector3::new(p.x, p.y, p.z), &nalgebra::Vector3::new(f.x, f.y, f.z));
            } else if let Some(body) = self.world.bodies.get_mut(*b) {
                self.saved.push((*b, body.user_force(), body.user_torque()));
                body.add_force_at_point(*f, *p, true);
            }
        }
        if let Some((b, t)) = self.lever_torque
            && let Some(body) = self.world.bodies.get_mut(b)
        {
            self.saved.push((b, body.user_force(), body.user_torque()));
            body.add_torque(t, true);
        }
        for (b, f, p) in &self.contacts.world_forces {
            if let Some(body) = self.world.bodies.get_mut(*b) {
                self.saved.push((*b, body.user_force(), body.user_torque()));
                body.add_force_at_point(*f, *p, true);
            }
        }
    }

    /// The second part of [`Self::step`]: Rapier steps the world (and finds the robot's
    /// contacts at its current pose).
    pub fn advance_world(&mut self) {
        self.world.step();
    }

    /// The last part of [`Self::step`]: the world bodies' forces restored, the contact and
    /// grasp forces on the robot, edan-model's integration, the robot's bodies placed.
    pub fn advance_robot(&mut self) {
        let dt = self.scene.sim.dt;
        for (b, f, t) in self.saved.iter().rev() {
            if let Some(body) = self.world.bodies.get_mut(*b) {
                body.reset_forces(false);
                body.reset_torques(false);
                body.add_force(*f, false);
                body.add_torque(*t, false);
            }
        }
        let who = Parties {
            leaf: self.door.as_ref().map(|d| d.leaf),
            lever: self.door.as_ref().map(|d| d.handle),
            hand: self.hand_body,
            lever_in_hand: self.lever_in_hand,
            palm_share: if self.grasp == GraspState::Holding { 1.0 - self.hold_share() } else { 1.0 },
            palm_stiffness: self.scene.grasp.stiffness,
        };
        self.contacts.compute(&self.world, &mut self.robot, who);
        // Released, the lever leaves the open fingers; from the first step the hand and the
        // lever no longer overlap, they collide again.
        if self.grasp != GraspState::Holding && !self.contacts.summary.hand_lever_overlap {
            self.lever_in_hand = false;
        }
        self.hold();
        // A degenerate inertia cannot come from a validated URDF; should it, the robot keeps
        // its state rather than integrate garbage.
        let _ = self.robot.dynamics.step(dt);
        self.robot.sync(&mut self.world);
        self.steps += 1;
    }

    /// The share of the hold still closed: 1 while holding, falling to 0 over the fingers'
    /// `open_time` once they open.
    fn hold_share(&self) -> f64 {
        match self.grasp_opening {
            Some(at) if self.scene.grasp.open_time > 0.0 => {
                (1.0 - (self.steps - at) as f64 * self.scene.sim.dt / self.scene.grasp.open_time).clamp(0.0, 1.0)
            }
            Some(_) => 0.0,
            None => 1.0,
        }
    }

    /// The grasp's compliant hold: a spring–damper between the anchor in the hand and the
    /// anchor on the lever, and a rotational one keeping the hand's orientation on the lever
    /// about the two axes across it (its own axis is free); beyond the breakaway force or
    /// torque the lever slips out of the hand (while the fingers open, both fade with the
    /// hold's share, so a weakening grip slips at that share of them).
    fn hold(&mut self) {
        self.grasp_force = Vector::ZERO;
        self.grasp_torque = nalgebra::Vector3::zeros();
        self.lever_torque = None;
        // The fingers are open: the hold is gone, what is left is the palm's contact.
        if self.grasp_opening.is_some() && self.hold_share() <= 0.0 {
            self.lose_grasp();
            return;
        }
        let (Some((a_hand, a_lever)), Some(d)) = (self.grasp_anchor, self.door.as_ref()) else { return };
        let g = self.scene.grasp;
        let x_hand = pose(&self.robot.body_pose(self.hand_body)) * a_hand;
        let lever = &self.world.bodies[d.handle];
        let x_lever = *lever.position() * a_lever;
        let xh = nalgebra::Vector3::new(x_hand.x, x_hand.y, x_hand.z);
        let vh = self.robot.point_velocity(self.hand_body, &xh);
        let vl = lever.velocity_at_point(x_lever);
        // The fingers draw the lever from where they caught it into the palm over `close_time`.
        let x_body = self.robot.body_pose(self.hand_body);
        let rest = match self.grasp_closing {
            Some((d0, at)) if g.close_time > 0.0 => {
                let r = 1.0 - (self.steps - at) as f64 * self.scene.sim.dt / g.close_time;
                if r <= 0.0 {
                    self.grasp_closing = None;
                }
                crate::convert::v3(&(x_body.rot * d0 * r.max(0.0)))
            }
            _ => Vector::ZERO,
        };
        let f_hand = (x_lever - x_hand - rest) * g.stiffness + (vl - Vector::new(vh.x, vh.y, vh.z)) * g.damping;
        // The twist of the hand on the lever since the catch (world rotation vector), and the
        // relative angular velocity, both without their part along the lever's own axis.
        let r_lever = crate::convert::mat(&lever.position().rotation);
        let u = r_lever.column(0).into_owned();
        let across = |v: nalgebra::Vector3<f64>| v - u * u.dot(&v);
        let tau_hand = match self.grasp_rot {
            Some(rel) => {
                let e = rotation_vector(&(x_body.rot * (r_lever * rel).transpose()));
                let w_rel = self.robot.angular_velocity(self.hand_body) - crate::convert::nv3(lever.angvel());
                -(across(e) * g.rotational_stiffness + across(w_rel) * g.rotational_damping)
            }
            None => nalgebra::Vector3::zeros(),
        };
        // Nothing that is not a number reaches the plant: a hold that cannot be evaluated lets go.
        if f_hand.length() > g.breakaway_force || tau_hand.norm() > g.breakaway_torque || !tau_hand.iter().all(|v| v.is_finite()) {
            self.grasp_anchor = None;
            self.grasp_rot = None;
            self.grasp = GraspState::ClosedEmpty;
            return;
        }
        // Opening, the fingers' grip fades (the palm's contact takes the rest, `Parties::palm_share`).
        let share = self.hold_share();
        let (f_hand, tau_hand) = (f_hand * share, tau_hand * share);
        self.grasp_torque = tau_hand;
        self.robot.apply_body_torque(self.hand_body, &tau_hand);
        self.lever_torque = Some((d.handle, crate::convert::v3(&-tau_hand)));
        self.grasp_force = f_hand;
        self.robot.apply_point_force(self.hand_body, &xh, &nalgebra::Vector3::new(f_hand.x, f_hand.y, f_hand.z));
        self.contacts.world_forces.push((d.handle, -f_hand, x_lever));
    }

    /// Ground truth now.
    pub fn ground_truth(&self) -> GroundTruth {
        let (xi, xid) = self.robot.root_state();
        let theta = xi[2];
        let x_ee = self.ee_pose();
        let (door_angle, handle_angle, latched, past) = match &self.door {
            Some(d) => {
                let a = d.cfg.along;
                let n = a[0].hypot(a[1]);
                let push = [-a[1] / n * d.cfg.opening_sign, a[0] / n * d.cfg.opening_sign];
                let past = (xi[0] - d.cfg.hinge[0]) * push[0] + (xi[1] - d.cfg.hinge[1]) * push[1];
                (d.angle(&self.world), d.handle_angle(&self.world), d.latched, past)
            }
            None => (0.0, 0.0, false, 0.0),
        };
        let (contact_force, door_contact_force, hand_door_contact_force) = self.contact_forces();
        let hand_force = self.grasp_force.length();
        GroundTruth {
            stamp: edan_hw::Stamp::at_tick(self.steps, (self.scene.sim.dt * 1e9).round() as u64),
            chair: xi,
            chair_eta: [xid[0] * theta.cos() + xid[1] * theta.sin(), xid[2]],
            beta: [self.joint(self.map.swivels[0]).0, self.joint(self.map.swivels[1]).0],
            ee: [x_ee.trans.x, x_ee.trans.y, x_ee.trans.z],
            door_angle,
            handle_angle,
            latched: latched as u8,
            contact_force,
            door_contact_force,
            hand_door_contact_force,
            hand_force,
            chair_past_door: past,
            reserved: [0; 7],
            user_distance: self.user_distance(),
            user_contact_force: self.contacts.summary.arm_user,
            chair_contact_force: self.contacts.summary.arm_chair,
            hand_torque: self.grasp_torque.norm(),
        }
    }

    /// Sum of contact force magnitudes between robot colliders and world colliders, N.
    pub fn contact_force(&self) -> f64 {
        self.contact_forces().0
    }

    /// Contact force magnitudes robot–world (wheels included), robot–door (leaf and lever, a
    /// part of the first) and hand–door (a part of the second) of the last step, N.
    pub fn contact_forces(&self) -> (f64, f64, f64) {
        let s = &self.contacts.summary;
        (s.robot_world, s.door, s.hand_door)
    }

    /// The smallest signed distance between the arm's colliders (their exact shapes: capsules
    /// and the hand's box) and the person in the seat, m (+∞ with nobody in it).
    pub fn user_distance(&self) -> f64 {
        let Some((b, body)) = &self.user else { return f64::INFINITY };
        let body = body.transformed(&self.robot.body_pose(*b));
        let spheres = body.parts.map(|p| (0.5 * (p.a + p.b), 0.5 * (p.b - p.a).norm() + p.radius));
        let mut best = f64::INFINITY;
        for (bi, x_local, shape) in &self.robot.arm_volumes {
            let x = self.robot.body_pose(*bi).mul(x_local);
            let vol = if let Some(c) = shape.as_capsule() {
                let (a, b) = (crate::convert::nv3(c.segment.a), crate::convert::nv3(c.segment.b));
                Shape::Capsule(Capsule { a: x.act_point(&a), b: x.act_point(&b), radius: c.radius })
            } else if let Some(c) = shape.as_cuboid() {
                Shape::Cuboid(Cuboid { pose: x, half: crate::convert::nv3(c.half_extents) })
            } else if let Some(s) = shape.as_ball() {
                Shape::Capsule(Capsule { a: x.trans, b: x.trans, radius: s.radius })
            } else {
                continue; // refused at build time (`SimWorld::new`): no other shape on the arm
            };
            let (mid, rad) = match &vol {
                Shape::Capsule(c) => (0.5 * (c.a + c.b), 0.5 * (c.b - c.a).norm() + c.radius),
                Shape::Cuboid(c) => (c.pose.trans, c.half.norm()),
            };
            for (p, (pm, pr)) in body.parts.iter().zip(&spheres) {
                if (mid - pm).norm() - rad - pr >= best {
                    continue;
                }
                let d = match &vol {
                    Shape::Capsule(c) => capsule_capsule(c, p).distance,
                    Shape::Cuboid(bx) => capsule_box(p, bx).distance,
                };
                best = best.min(d);
            }
        }
        best
    }

    /// World pose of the end-effector frame (tcp).
    pub fn ee_pose(&self) -> Se3 {
        let f = &self.robot.model.frames[self.ee_frame];
        self.robot.body_pose(f.parent).mul(&f.placement)
    }

    /// Close (`true`) or open the hand. The fingers hold the lever if the tcp is within the
    /// scene's `grasp.position_tolerance` of the lever's centre line (between its pivot and
    /// its end) and the hand's approach axis (tcp z) is within `grasp.orientation_tolerance_deg`
    /// of perpendicular to the lever; the hold then anchors where they closed (the tcp's
    /// projection on the lever). Otherwise the hand closes empty. Opening lets go.
    pub fn set_hand(&mut self, close: bool) {
        match (close, self.grasp) {
            (true, GraspState::Open) => {
                let x_ee = self.ee_pose();
                let anchor = self.door.as_ref().and_then(|d| {
                    let g = self.scene.grasp;
                    let lp = *self.world.bodies[d.handle].position();
                    // The lever runs from its pivot along its −x for `handle_length`.
                    let p = Vector::new(x_ee.trans.x, x_ee.trans.y, x_ee.trans.z);
                    let local = lp.inverse() * p;
                    let along = (-local.x).clamp(0.0, d.cfg.handle_length);
                    let on_axis = Vector::new(-along, 0.0, 0.0);
                    let radial = (local - on_axis).length();
                    let axis_w = lp.rotation * Vector::X;
                    let z = x_ee.rot.column(2);
                    let tilt = (z.x * axis_w.x + z.y * axis_w.y + z.z * axis_w.z).abs().min(1.0).asin();
                    let inside = local.x <= 0.0 && -local.x <= d.cfg.handle_length + g.position_tolerance;
                    if inside && radial <= g.position_tolerance && tilt <= g.orientation_tolerance_deg.to_radians() {
                        // The fingers pull the lever against the palm: the hold's anchor in the
                        // hand is a lever half-width in front of the palm face (the tcp).
                        let f = &self.robot.model.frames[self.ee_frame];
                        let x_hand = f
                            .placement
                            .mul(&Se3::new(nalgebra::Matrix3::identity(), nalgebra::Vector3::new(0.0, 0.0, crate::door::LEVER_HALF_WIDTH)));
                        Some((Vector::new(x_hand.trans.x, x_hand.trans.y, x_hand.trans.z), on_axis))
                    } else {
                        None
                    }
                });
                match anchor {
                    Some(a) => {
                        let x_body = self.robot.body_pose(self.hand_body);
                        let lp = self.door.as_ref().map(|d| *self.world.bodies[d.handle].position());
                        if let Some(lp) = lp {
                            let off = lp * a.1 - pose(&x_body) * a.0;
                            self.grasp_closing = Some((x_body.rot.transpose() * crate::convert::nv3(off), self.steps));
                            self.grasp_rot = Some(crate::convert::mat(&lp.rotation).transpose() * x_body.rot);
                        }
                        self.grasp_anchor = Some(a);
                        self.grasp = GraspState::Holding;
                        self.lever_in_hand = true;
                    }
                    None => self.grasp = GraspState::ClosedEmpty,
                }
            }
            // The fingers open over `open_time` (the hold fades in `hold`); the hand holds
            // the lever until they are open.
            (false, GraspState::Holding) => {
                if self.grasp_opening.is_none() {
                    self.grasp_opening = Some(self.steps);
                }
            }
            (false, GraspState::ClosedEmpty) => self.lose_grasp(),
            // Closed again while opening: the fingers grip again where they are.
            (true, GraspState::Holding) => self.grasp_opening = None,
            (true, GraspState::ClosedEmpty) | (false, GraspState::Open) => {}
        }
    }

    /// The hand lets go at once and reports open: the hold is gone this step, not faded over
    /// the fingers' opening time (the injected lost-grasp fault; also the end of that
    /// opening, and an empty closed hand opening).
    pub fn lose_grasp(&mut self) {
        self.grasp_anchor = None;
        self.grasp_closing = None;
        self.grasp_opening = None;
        self.grasp_rot = None;
        self.grasp = GraspState::Open;
    }

    /// The world points of the hold's two anchors (hand, lever), while holding.
    pub fn grasp_anchors(&self) -> Option<(Vector, Vector)> {
        let ((a_hand, a_lever), d) = (self.grasp_anchor?, self.door.as_ref()?);
        Some((pose(&self.robot.body_pose(self.hand_body)) * a_hand, *self.world.bodies[d.handle].position() * a_lever))
    }

    /// Render a depth image into `out` if one is due at this step (30 Hz by default).
    pub fn render_depth_if_due(&mut self, out: &mut edan_hw::DepthImage) -> bool {
        let dt = self.scene.sim.dt;
        let steps = self.steps;
        let x_c = self.chair_pose();
        let stamp = edan_hw::Stamp::at_tick(steps, (dt * 1e9).round() as u64);
        match &mut self.camera {
            Some(cam) if cam.due(steps, dt) => {
                cam.render(&self.world, &x_c, &mut self.camera_rng, stamp, out);
                true
            }
            Some(_) | None => false,
        }
    }

    /// Pose of C in the floor frame.
    pub fn chair_pose(&self) -> Se3 {
        let (xi, _) = self.robot.root_state();
        Se3::new(
            *nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), xi[2]).matrix(),
            nalgebra::Vector3::new(xi[0], xi[1], 0.0),
        )
    }
}

#[cfg(test)]
mod tests {
    use super::rotation_vector;
    use nalgebra::{Rotation3, Vector3};

    #[test]
    fn the_rotation_vector_is_a_number_at_and_near_the_identity() {
        // A small rotation in a matrix a little off orthonormal (a product of placements):
        // its trace above 3.
        let small = Vector3::new(1.0, 2.0, -0.5) * 1e-6;
        let m = Rotation3::from_scaled_axis(small).matrix() * (1.0 + 1e-11);
        assert!(m.trace() > 3.0);
        // (`Rotation3::scaled_axis` gives NaN here: what reached the plant in sweep run 2.)
        let e = rotation_vector(&m);
        assert!(e.iter().all(|v| v.is_finite()) && (e - small).norm() < 1e-9, "{e:?}");
        // And it is the rotation's: 0.3 rad about a tilted axis.
        let axis = Vector3::new(0.2, -0.5, 0.8).normalize();
        let r = Rotation3::from_scaled_axis(axis * 0.3);
        assert!((rotation_vector(r.matrix()) - axis * 0.3).norm() < 1e-12);
    }
}
