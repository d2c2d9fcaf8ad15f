//! What the tick executor needs from hardware: read a sensor frame and the input device,
//! write a command frame, advance (simulation) — behind one trait, so the in-process
//! simulator, a separate simulator process and a real robot are interchangeable.

use crate::cdr::GroundTruthMsg;
use edan_hw::*;
use edan_sim::backend::SimRobot;
use edan_sim::scene::Scene;
use edan_sim::world::SimWorld;

/// A backend of the tick executor.
pub trait Backend {
    /// This tick's sensor frame and input-device frame.
    fn read(&mut self, sensor: &mut SensorFrame, input: &mut InputFrame) -> std::result::Result<(), String>;
    /// Write the tick's command.
    fn write(&mut self, cmd: &CommandFrame) -> std::result::Result<(), String>;
    /// Advance one control period (simulation; hardware advances by itself).
    fn step(&mut self);
    /// Ground truth, where the backend knows it.
    fn ground_truth(&self) -> Option<GroundTruthMsg>;
    /// Whether a depth image is due at this tick.
    fn depth_due(&self) -> bool {
        false
    }
    /// Render or read the depth image due at this tick into `out`; false when none is due.
    fn read_depth(&mut self, _out: &mut DepthImage) -> std::result::Result<bool, String> {
        Ok(false)
    }
    /// The in-process simulator, for a scripted user's hands on its devices.
    fn as_sim(&mut self) -> Option<&mut SimBackend> {
        None
    }
}

/// The simulated EDAN in this process, with the scripted user's hands on its input devices.
pub struct SimBackend {
    /// The simulated robot.
    pub robot: SimRobot,
    /// External force on the hand this tick (floor-frame N), applied at its centre of mass.
    pub hand_force: [f64; 3],
}

impl SimBackend {
    /// Build the world of `scene` with `seed`, configure and activate it.
    pub fn new(mut scene: Scene, seed: u64) -> std::result::Result<SimBackend, String> {
        scene.sim.seed = seed;
        let world = SimWorld::new(scene).map_err(|e| e.to_string())?;
        let mut robot = SimRobot::new(world);
        robot.configure().map_err(|e| e.to_string())?;
        robot.activate().map_err(|e| e.to_string())?;
        Ok(SimBackend { robot, hand_force: [0.0; 3] })
    }
}

impl Backend for SimBackend {
    fn read(&mut self, s: &mut SensorFrame, input: &mut InputFrame) -> std::result::Result<(), String> {
        let r = &mut self.robot;
        let e = |x: HwError| x.to_string();
        s.stamp = r.stamp();
        s.encoders = r.read_encoders().map_err(e)?;
        s.arm = r.read_arm().map_err(e)?;
        s.hand = r.read_hand().map_err(e)?;
        s.head_switch = r.read_switch().map_err(e)?;
        *input = r.read_input().map_err(e)?;
        Ok(())
    }

    fn write(&mut self, c: &CommandFrame) -> std::result::Result<(), String> {
        let r = &mut self.robot;
        let e = |x: HwError| x.to_string();
        r.write_arm(&c.arm).map_err(e)?;
        r.write_analog(&c.analog).map_err(e)?;
        r.write_hand(&c.hand).map_err(e)?;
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

    fn as_sim(&mut self) -> Option<&mut SimBackend> {
        Some(self)
    }

    fn depth_due(&self) -> bool {
        let sim = &self.robot.sim;
        sim.camera.as_ref().is_some_and(|c| c.due(sim.steps, sim.scene.sim.dt))
    }

    fn read_depth(&mut self, out: &mut DepthImage) -> std::result::Result<bool, String> {
        self.robot.read_depth(out).map_err(|e| e.to_string())
    }

    fn ground_truth(&self) -> Option<GroundTruthMsg> {
        let g = self.robot.sim.ground_truth();
        Some(GroundTruthMsg {
            stamp: self.robot.stamp(),
            chair: g.chair,
            chair_eta: g.chair_eta,
            beta: g.beta,
            ee: g.ee,
            door_angle: g.door_angle,
            handle_angle: g.handle_angle,
            contact_force: g.contact_force,
            door_contact_force: g.door_contact_force,
            hand_door_contact_force: g.hand_door_contact_force,
            hand_force: g.hand_force,
            chair_past_door: g.chair_past_door,
            latched: g.latched as u8,
            reserved: [0; 7],
        })
    }
}
