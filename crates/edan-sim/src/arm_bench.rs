//! The arm alone on a fixed chair (the chair's frame C is the world): the setting of the
//! model-versus-simulator cross-checks and of the arm step-time benchmark.

use crate::error::Result;
use crate::robot::{RobotBodies, RobotSpec, build_robot};
use edan_model::{Model, Se3, edan};
use rapier3d_f64::prelude::*;

/// A Rapier world holding only the arm on a fixed root.
pub struct ArmBench {
    /// The physics world.
    pub world: PhysicsWorld,
    /// The robot's bodies and joints.
    pub robot: RobotBodies,
}

impl ArmBench {
    /// Build from the packaged URDF, arm at `q0`, with time step `dt` and Rapier's default
    /// 4 substeps (the setting of the physics validation tests).
    pub fn new(q0: &[f64], dt: f64) -> Result<ArmBench> {
        Self::with_substeps(q0, dt, 4)
    }

    /// As [`Self::new`] with `substeps` solver substeps per step.
    pub fn with_substeps(q0: &[f64], dt: f64, substeps: usize) -> Result<ArmBench> {
        let path = edan::default_urdf_path();
        let text = std::fs::read_to_string(&path).map_err(|source| crate::SimError::Io { path: path.display().to_string(), source })?;
        let model = Model::from_urdf_str_with(&text, &edan::arm_options())?;
        let urdf = urdf_rs::read_from_string(&text)
            .map_err(|e| crate::SimError::Parse { path: path.display().to_string(), what: e.to_string() })?;
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -edan_model::urdf::STANDARD_GRAVITY);
        world.integration_parameters.dt = dt;
        world.integration_parameters.num_solver_iterations = substeps.max(1);
        let spec = RobotSpec {
            fixed_root: true,
            planar_root: false,
            root_pose: Se3::identity(),
            drive_wheel_radius_scale: 1.0,
            wheel_links: vec![],
            drive_wheel_links: vec![],
            tyre_friction: 1.0,
        };
        let robot = build_robot(&mut world, model, &urdf, &spec)?;
        robot.set_configuration(&mut world, q0);
        Ok(ArmBench { world, robot })
    }

    /// One step with joint torques `tau`.
    pub fn step(&mut self, tau: &[f64]) {
        self.robot.reset_forces(&mut self.world);
        self.robot.apply_joint_torques(&mut self.world, tau);
        self.world.step();
    }

    /// Joint angles and rates.
    pub fn state(&self) -> (Vec<f64>, Vec<f64>) {
        let n = self.robot.model.nv();
        let mut q = vec![0.0; n];
        let mut v = vec![0.0; n];
        for i in 1..=n {
            let (a, b) = self.robot.joint_state(&self.world, i);
            q[i - 1] = a;
            v[i - 1] = b;
        }
        (q, v)
    }
}
