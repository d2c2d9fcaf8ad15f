//! The simulated EDAN in this process behind edan-runtime's [`Backend`]: the devices of
//! `edan_sim::SimRobot`, the scripted user's hands on its input devices and a push on the
//! hand, and the world's ground truth for the recording (read by the caller through
//! [`SimBackend::ground_truth`], never by the controller).

use edan_hw::*;
use edan_runtime::backend::{Backend, BackendError, CameraInfo};
use edan_sim::backend::SimRobot;
use edan_sim::scene::Scene;
use edan_sim::world::SimWorld;

/// The simulated EDAN in this process.
pub struct SimBackend {
    /// The simulated robot.
    pub robot: SimRobot,
    /// External force on the hand this tick (floor-frame N), applied at its centre of mass.
    pub hand_force: [f64; 3],
}

impl SimBackend {
    /// Build the world of `scene` with `seed`, configure and activate it.
    pub fn new(mut scene: Scene, seed: u64) -> crate::Result<SimBackend> {
        scene.sim.seed = seed;
        let world = SimWorld::new(scene)?;
        let mut robot = SimRobot::new(world);
        let hw = |e: HwError| crate::Error::Runtime(BackendError::Device(e).into());
        robot.configure().map_err(hw)?;
        robot.activate().map_err(hw)?;
        Ok(SimBackend { robot, hand_force: [0.0; 3] })
    }

    /// The world's ground truth now (for the recording and the metrics).
    pub fn ground_truth(&self) -> Option<GroundTruth> {
        Some(self.robot.sim.ground_truth())
    }
}

impl Backend for SimBackend {
    fn read(&mut self, s: &mut SensorFrame, input: &mut InputFrame) -> std::result::Result<(), BackendError> {
        let r = &mut self.robot;
        s.stamp = r.stamp();
        s.encoders = r.read_encoders()?;
        s.arm = r.read_arm()?;
        s.hand = r.read_hand()?;
        s.head_switch = r.read_switch()?;
        *input = r.read_input()?;
        Ok(())
    }

    fn write(&mut self, c: &CommandFrame) -> std::result::Result<(), BackendError> {
        let r = &mut self.robot;
        r.write_arm(&c.arm)?;
        r.write_analog(&c.analog)?;
        r.write_hand(&c.hand)?;
        Ok(())
    }

    fn step(&mut self) {
        let sim = &mut self.robot.sim;
        sim.external_forces.clear();
        if self.hand_force.iter().any(|f| *f != 0.0) {
            let hand = sim.robot.bodies[sim.robot.model.frames[sim.ee_frame].parent];
            let at = sim.world.bodies[hand].center_of_mass();
            let f = self.hand_force;
            sim.external_forces.push((hand, edan_sim::rapier::math::Vector::new(f[0], f[1], f[2]), at));
        }
        self.robot.step();
    }

    fn camera(&self) -> Option<CameraInfo> {
        let sc = &self.robot.sim.scene;
        sc.camera.enabled.then_some(CameraInfo { rate_hz: sc.camera.rate_hz })
    }

    fn depth_ready(&self) -> bool {
        let sim = &self.robot.sim;
        sim.camera.as_ref().is_some_and(|c| c.due(sim.steps, sim.scene.sim.dt))
    }

    fn read_depth(&mut self, out: &mut DepthImage) -> std::result::Result<bool, BackendError> {
        Ok(self.robot.read_depth(out)?)
    }
}
