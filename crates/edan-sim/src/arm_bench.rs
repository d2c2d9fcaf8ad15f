//! The arm alone on a fixed chair (the chair's frame C is the world): the setting of the
//! model-versus-simulator cross-checks and of the arm step-time benchmark. The same robot
//! code as the world's (edan-model's dynamics, kinematic Rapier bodies for its colliders),
//! with nothing to touch.

use crate::contact::material;
use crate::error::Result;
use crate::robot::{RobotBodies, RobotSpec, build_robot};
use edan_model::{Model, Se3, edan};
use rapier3d_f64::prelude::*;

/// The arm on a fixed root in an otherwise empty world.
pub struct ArmBench {
    /// The physics world.
    pub world: PhysicsWorld,
    /// The robot's dynamics and bodies.
    pub robot: RobotBodies,
    /// Step, s.
    pub dt: f64,
}

impl ArmBench {
    /// Build from the packaged URDF, arm at `q0` at rest, time step `dt`, no friction.
    pub fn new(q0: &[f64], dt: f64) -> Result<ArmBench> {
        let path = edan::default_urdf_path().map_err(edan_model::ModelError::from)?;
        let text = std::fs::read_to_string(&path).map_err(|source| crate::SimError::Io { path: path.display().to_string(), source })?;
        let model = Model::from_urdf_str_with(&text, &edan::arm_options())?;
        let urdf = urdf_rs::read_from_string(&text)
            .map_err(|e| crate::SimError::Parse { path: path.display().to_string(), what: e.to_string() })?;
        let mut world = PhysicsWorld::new();
        world.integration_parameters.dt = dt;
        let spec = RobotSpec {
            root_pose: Se3::identity(),
            drive_wheel_radius_scale: 1.0,
            wheel_links: vec![],
            drive_wheel_links: vec![],
            materials: vec![],
            default_material: material::ARM,
            arm_links: vec![],
            chair_links: vec![],
        };
        let mut robot = build_robot(&mut world, model, &urdf, &spec)?;
        robot.set_configuration(&mut world, q0);
        Ok(ArmBench { world, robot, dt })
    }

    /// One step with joint torques `tau`.
    pub fn step(&mut self, tau: &[f64]) {
        self.robot.reset_forces();
        self.robot.apply_joint_torques(tau);
        let _ = self.robot.dynamics.step(self.dt);
        self.robot.sync(&mut self.world);
    }

    /// Joint angles and rates.
    pub fn state(&self) -> (Vec<f64>, Vec<f64>) {
        (self.robot.dynamics.q.as_slice().to_vec(), self.robot.dynamics.v.as_slice().to_vec())
    }
}
