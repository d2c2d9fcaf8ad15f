//! The simulated world: floor, walls, the chair with its arm on its wheels, the power
//! module, the door, the camera, and ground truth. One [`SimWorld::step`] is one control
//! period.

use crate::camera::DepthCameraSim;
use crate::convert::se3;
use crate::door::Door;
use crate::error::{Result, SimError};
use crate::power_module::PowerModule;
use crate::rng::SimRng;
use crate::robot::{RobotBodies, RobotSpec, build_robot, groups};
use crate::scene::Scene;
use crate::tyre::{TyreParams, Tyres};
use edan_hw::{GraspState, GroundTruth};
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
    grasp_joint: Option<ImpulseJointHandle>,
    tau_all: Vec<f64>,
}

/// The hand holds the handle when it closes within this distance of the grip point, m.
pub const GRASP_RADIUS: f64 = 0.04;

impl SimWorld {
    /// Build from a scene file.
    pub fn from_scene_file(path: impl AsRef<std::path::Path>) -> Result<SimWorld> {
        Self::new(Scene::load(path)?)
    }

    /// Build from a validated scene.
    pub fn new(scene: Scene) -> Result<SimWorld> {
        let urdf_path = scene.urdf_path();
        let p = urdf_path.display().to_string();
        let urdf_err = |what: String| SimError::Urdf { path: p.clone(), what };
        let text = std::fs::read_to_string(&urdf_path).map_err(|e| urdf_err(e.to_string()))?;
        let model = Model::from_urdf_str(&text).map_err(|e| urdf_err(e.to_string()))?;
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
        let params = edan_model::platform::PlatformParams::from_model(&model)?;
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -edan_model::urdf::STANDARD_GRAVITY);
        world.integration_parameters.dt = scene.sim.dt;
        // Coulomb friction per contact point: the default "simplified" model adds a twist
        // constraint per manifold that would resist wheels and casters turning on the spot.
        world.integration_parameters.friction_model = FrictionModel::Coulomb;
        world.integration_parameters.num_solver_iterations = scene.sim.solver_iterations;
        world.integration_parameters.num_internal_pgs_iterations = scene.sim.pgs_iterations;
        // Contacts may penetrate by this much before being pushed apart; it shortens the
        // wheels' effective rolling radius, so keep it well below the tyre's own deflection.
        world.integration_parameters.normalized_allowed_linear_error = scene.sim.allowed_penetration;
        // Floor: its top face is z = 0.
        let floor = world.bodies.insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -0.05)));
        let floor_col = ColliderBuilder::cuboid(50.0, 50.0, 0.05)
            .friction(1.0)
            .collision_groups(InteractionGroups::new(groups::FLOOR, groups::WHEELS, InteractionTestMode::And))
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
                .build();
            world.colliders.insert_with_parent(c, b, &mut world.bodies);
        }
        let s = scene.robot.start;
        let root_pose = Se3::new(
            *nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), s[2]).matrix(),
            nalgebra::Vector3::new(s[0], s[1], 0.0),
        );
        // Effective masses of the tyre contact directions, from the joint-space inertia at
        // q = 0 (plus the armatures set below).
        let m_diag = {
            let mut d = edan_model::Data::new(&model);
            edan_model::crba(&model, &mut d, &vec![0.0; model.nv()]).diagonal()
        };
        let total_mass = model.total_mass();
        let spec = RobotSpec {
            fixed_root: false,
            planar_root: true,
            root_pose,
            drive_wheel_radius_scale: scene.tyres.rolling_radius_scale,
            wheel_links: vec!["wheel_right".into(), "wheel_left".into(), "caster_right_wheel".into(), "caster_left_wheel".into()],
            drive_wheel_links: vec!["wheel_right".into(), "wheel_left".into()],
            tyre_friction: scene.tyres.friction,
        };
        let robot = build_robot(&mut world, model, &urdf, &spec)?;
        let mut q0 = vec![0.0; robot.model.nv()];
        for k in 0..8 {
            q0[map.arm[k] - 1] = scene.robot.arm_q[k];
        }
        robot.set_state(&mut world, s, &q0);
        // Joint friction (Coulomb, Rapier's joint friction constraint) and viscous damping.
        let dofs: Vec<(usize, f64, f64)> = (0..8)
            .map(|k| (map.arm[k], scene.robot.joint_friction[k], scene.robot.joint_viscous[k]))
            .chain(map.wheels.iter().map(|&w| (w, scene.robot.wheel_rolling_resistance, 0.0)))
            .chain(map.swivels.iter().map(|&w| (w, scene.robot.caster_swivel_friction, 0.0)))
            .chain(map.caster_wheels.iter().map(|&w| (w, scene.robot.caster_wheel_friction, 0.0)))
            .filter_map(|(j, f, d)| robot.dof_index(&world, j).map(|i| (i, f, d)))
            .collect();
        let motor_dofs: Vec<usize> = map.wheels.iter().filter_map(|&w| robot.dof_index(&world, w)).collect();
        let caster_dofs: Vec<usize> =
            map.swivels.iter().chain(map.caster_wheels.iter()).filter_map(|&w| robot.dof_index(&world, w)).collect();
        if let Some(mb) = robot.multibody_mut(&mut world) {
            for (i, f, d) in dofs {
                mb.frictions_mut()[i] = f;
                mb.damping_mut()[i] = d;
            }
            // The drive motors' rotor inertia, reflected through the gearbox.
            for i in motor_dofs {
                mb.armature_mut()[i] = scene.robot.wheel_motor_inertia;
            }
            // Casters: a small armature on swivel and spin keeps the explicit tyre forces
            // stable at 1 ms with stiff slip (see `tyre`); it is part of the stated model.
            for i in caster_dofs.iter().copied() {
                mb.armature_mut()[i] = CASTER_ARMATURE;
            }
        }
        let r_eff = params.wheel_radius * scene.tyres.rolling_radius_scale;
        let sw = map.swivels[0] - 1;
        let cw = map.caster_wheels[0] - 1;
        let wh = map.wheels[0] - 1;
        let tyres = Tyres {
            p: TyreParams {
                mu: scene.tyres.friction,
                r_eff,
                v_long: scene.tyres.slip_scale,
                v_lat: scene.tyres.lateral_slip_scale,
                v_caster: scene.tyres.caster_slip_scale,
            },
            geom: params,
            m_eff: [
                (m_diag[wh] + scene.robot.wheel_motor_inertia) / (r_eff * r_eff),
                (m_diag[cw] + CASTER_ARMATURE) / params.casters[0].radius.powi(2),
                (m_diag[sw] + CASTER_ARMATURE) / params.casters[0].trail.powi(2),
                total_mass,
            ],
            state: Default::default(),
            mu_scale: [1.0; 4],
        };
        // The arm starts braked, as the real LWR does until it is activated.
        robot.set_brakes(&mut world, &map.arm, true);
        let door = match &scene.door {
            Some(d) => Some(Door::build(&mut world, d)?),
            None => None,
        };
        let power = PowerModule::new(scene.power_module.clone(), scene.analog_port, params.wheel_radius, params.track);
        let nv = robot.model.nv();
        let rng = SimRng::new(scene.sim.seed);
        let camera_rng = SimRng::new(scene.sim.seed ^ 0x00ca_3e4a_d3b7_0001);
        let camera = if scene.camera.enabled {
            let f = robot.model.frame_id(edan::FRAME_CAMERA)?;
            let fr = &robot.model.frames[f];
            if fr.parent != 0 {
                return Err(SimError::Geometry { link: fr.name.clone(), what: "the camera must be fixed to the chair".into() });
            }
            Some(DepthCameraSim::new(scene.camera.clone(), fr.placement))
        } else {
            None
        };
        let neutral = scene.analog_port.reference_volts;
        Ok(SimWorld {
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
            grasp_joint: None,
            tau_all: vec![0.0; nv],
        })
    }

    /// Simulated time, s.
    pub fn time(&self) -> f64 {
        self.steps as f64 * self.scene.sim.dt
    }

    /// Angle and rate of an edan-model joint.
    pub fn joint(&self, i: usize) -> (f64, f64) {
        self.robot.joint_state(&self.world, i)
    }

    /// One control period: the power module turns the port volts into wheel torques, the
    /// arm torques and the door's spring, closer and latch act, then Rapier steps.
    pub fn step(&mut self) {
        let dt = self.scene.sim.dt;
        let rates = [self.joint(self.map.wheels[0]).1, self.joint(self.map.wheels[1]).1];
        let wheel_tau = self.power.update(self.analog_volts, rates, dt);
        self.tau_all.fill(0.0);
        for k in 0..8 {
            self.tau_all[self.map.arm[k] - 1] = self.arm_tau[k];
        }
        self.tau_all[self.map.wheels[0] - 1] = wheel_tau[0];
        self.tau_all[self.map.wheels[1] - 1] = wheel_tau[1];
        self.robot.reset_forces(&mut self.world);
        self.robot.apply_joint_torques(&mut self.world, &self.tau_all);
        self.tyres.apply(&mut self.world, &self.robot, &self.map, wheel_tau, dt);
        // The door's own torques first (they persist on its bodies from step to step), so that
        // an external force on a door body this step is taken back without taking them too.
        if let Some(d) = &mut self.door {
            d.pre_step(&mut self.world);
        }
        // External forces act for this step only: remember what the bodies carried before
        // and restore it after the step (non-robot bodies are not reset every step).
        let mut saved = Vec::with_capacity(self.external_forces.len());
        for (b, f, p) in &self.external_forces {
            if let Some(body) = self.world.bodies.get_mut(*b) {
                saved.push((*b, body.user_force(), body.user_torque()));
                body.add_force_at_point(*f, *p, true);
            }
        }
        self.world.step();
        for (b, f, t) in saved.into_iter().rev() {
            if let Some(body) = self.world.bodies.get_mut(b) {
                body.reset_forces(false);
                body.reset_torques(false);
                body.add_force(f, false);
                body.add_torque(t, false);
            }
        }
        self.steps += 1;
    }

    /// Ground truth now.
    pub fn ground_truth(&self) -> GroundTruth {
        let (xi, xid) = self.robot.root_state(&self.world);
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
        let hand_force = match self.grasp_joint.and_then(|j| self.world.impulse_joints.get(j)) {
            Some(j) => (j.impulses[0].powi(2) + j.impulses[1].powi(2) + j.impulses[2].powi(2)).sqrt() / self.scene.sim.dt,
            None => 0.0,
        };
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
        }
    }

    /// Sum of contact force magnitudes between robot colliders and world colliders, N.
    pub fn contact_force(&self) -> f64 {
        self.contact_forces().0
    }

    /// Contact force magnitudes robot–world, robot–door leaf (a part of the first) and
    /// hand–door leaf (a part of the second), N.
    pub fn contact_forces(&self) -> (f64, f64, f64) {
        let dt = self.scene.sim.dt;
        let leaf = self.door.as_ref().map(|d| d.leaf);
        let hand = Some(self.robot.bodies[self.robot.model.frames[self.ee_frame].parent]);
        let mut door = 0.0;
        let mut hand_door = 0.0;
        let mut total = 0.0;
        for pair in self.world.narrow_phase.contact_pairs() {
            let (Some(c1), Some(c2)) = (self.world.colliders.get(pair.collider1), self.world.colliders.get(pair.collider2)) else {
                continue;
            };
            let g1 = c1.collision_groups().memberships;
            let g2 = c2.collision_groups().memberships;
            let robot_world = (g1.intersects(groups::ROBOT) && g2.intersects(groups::WORLD))
                || (g2.intersects(groups::ROBOT) && g1.intersects(groups::WORLD));
            if robot_world {
                let f = pair.total_impulse_magnitude() / dt;
                total += f;
                if leaf.is_some() && (c1.parent() == leaf || c2.parent() == leaf) {
                    door += f;
                    if c1.parent() == hand || c2.parent() == hand {
                        hand_door += f;
                    }
                }
            }
        }
        (total, door, hand_door)
    }

    /// World pose of the end-effector frame (tcp).
    pub fn ee_pose(&self) -> Se3 {
        let f = &self.robot.model.frames[self.ee_frame];
        se3(self.world.bodies[self.robot.bodies[f.parent]].position()).mul(&f.placement)
    }

    /// Close (`true`) or open the hand. Closing within [`GRASP_RADIUS`] of the door handle's
    /// grip point holds the handle at that point (a ball joint); opening lets go.
    pub fn set_hand(&mut self, close: bool) {
        match (close, self.grasp) {
            (true, GraspState::Open) => {
                let ee = self.ee_pose().trans;
                let near = self.door.as_ref().map(|d| {
                    let g = d.grip_point(&self.world);
                    ((g.x - ee.x).powi(2) + (g.y - ee.y).powi(2) + (g.z - ee.z).powi(2)).sqrt() < GRASP_RADIUS
                });
                if let (Some(true), Some(d)) = (near, self.door.as_ref()) {
                    let hand_body = self.robot.bodies[self.robot.model.frames[self.ee_frame].parent];
                    // The fingers close around the lever at the tcp: a ball joint there. They
                    // carry force but let the lever turn in the grip (a rigid weld made the
                    // hand–lever–leaf loop too stiff to press the lever, see ARCHITECTURE.md).
                    let x_hand = *self.world.bodies[hand_body].position();
                    let x_handle = *self.world.bodies[d.handle].position();
                    let p = Vector::new(ee.x, ee.y, ee.z);
                    let joint =
                        SphericalJointBuilder::new().local_anchor1(x_hand.inverse() * p).local_anchor2(x_handle.inverse() * p).build();
                    self.grasp_joint = Some(self.world.impulse_joints.insert(hand_body, d.handle, joint, true));
                    self.grasp = GraspState::Holding;
                } else {
                    self.grasp = GraspState::ClosedEmpty;
                }
            }
            (false, GraspState::Holding | GraspState::ClosedEmpty) => {
                if let Some(j) = self.grasp_joint.take() {
                    self.world.impulse_joints.remove(j, true);
                }
                self.grasp = GraspState::Open;
            }
            (true, GraspState::Holding | GraspState::ClosedEmpty) | (false, GraspState::Open) => {}
        }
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
        let (xi, _) = self.robot.root_state(&self.world);
        Se3::new(
            *nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), xi[2]).matrix(),
            nalgebra::Vector3::new(xi[0], xi[1], 0.0),
        )
    }
}
