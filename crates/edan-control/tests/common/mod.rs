//! Shared set-up of the closed-loop tests on the simulated EDAN.
#![allow(dead_code)]

use edan_control::*;
use edan_hw::*;
use edan_model::platform::PlatformParams;
use edan_model::{Model, edan};
use edan_sim::backend::SimRobot;
use edan_sim::world::SimWorld;

/// The arm model (root at C).
pub fn arm() -> Model {
    Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::arm_options()).unwrap()
}

/// The simulated robot on the open floor, configured and active.
pub fn open_floor_robot() -> SimRobot {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/open_floor.toml");
    let mut r = SimRobot::new(SimWorld::from_scene_file(p).unwrap());
    r.configure().unwrap();
    r.activate().unwrap();
    r
}

/// The `[control.*]` tables of the packaged configuration, assets/edan.toml.
pub fn packaged() -> ControlConfig {
    #[derive(serde::Deserialize)]
    struct File {
        control: ControlConfig,
    }
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/edan.toml");
    toml::from_str::<File>(&std::fs::read_to_string(path).unwrap()).unwrap().control
}

/// The `[hardware]` table of the packaged configuration: what the controller knows of the
/// chair's devices (its encoders, analog port and input map).
#[derive(serde::Deserialize)]
pub struct Hardware {
    pub encoders: EncoderConfig,
    pub analog_port: AnalogPortConfig,
    pub chair_map: ChairInputMap,
}

pub fn packaged_hardware() -> Hardware {
    #[derive(serde::Deserialize)]
    struct File {
        hardware: Hardware,
    }
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/edan.toml");
    toml::from_str::<File>(&std::fs::read_to_string(path).unwrap()).unwrap().hardware
}

/// The gain schedule tuned on the simulated chair (assets/edan.toml `[control.velocity]`).
pub fn scheduled() -> VelocityControlConfig {
    packaged().velocity
}

/// The platform path of a tick: the velocity PI of Eq. (8) through the chair's inverted
/// input map to the analog port, with the encoder velocity estimate.
pub struct Platform {
    pub vel: VelocityController,
    pub est: WheelVelocity,
    pub dec: EncoderDecoder,
    pub map: ChairInputMap,
    pub port: AnalogPortConfig,
}

impl Platform {
    /// For the robot `r` with velocity controller `cfg` and a 20-tick velocity window.
    pub fn new(r: &SimRobot, cfg: VelocityControlConfig) -> Platform {
        // What the controller knows of the chair comes from its own configuration, not the scene.
        let hw = packaged_hardware();
        Platform {
            vel: VelocityController::new(cfg),
            est: WheelVelocity::new(PlatformParams::from_model(&r.sim.robot.model).unwrap(), 20),
            dec: EncoderDecoder::new(hw.encoders),
            map: hw.chair_map,
            port: hw.analog_port,
        }
    }

    /// Read the encoders: wheel angles and the velocity estimate.
    pub fn sense(&mut self, r: &mut SimRobot, dt: f64) -> ([f64; 2], [f64; 2]) {
        let phi = self.dec.update(r.read_encoders().unwrap().counts);
        (phi, self.est.update(phi, dt))
    }

    /// Track `eta_d` given the estimate `eta`: write the analog port.
    pub fn drive(&mut self, r: &mut SimRobot, eta_d: [f64; 2], eta: [f64; 2], dt: f64) {
        let u = self.vel.update(eta_d, eta, dt);
        let (volts, _) = self.port.command_to_volts(self.map.to_normalized(u, eta[0]));
        r.write_analog(&AnalogCommand { stamp: r.stamp(), volts, ..Default::default() }).unwrap();
    }
}

/// A small task around one state under test.
pub fn one_state(fixture: &str, map: &str, platform: &str, when: &str) -> String {
    format!(
        r#"name = "t"
initial = "s"
speed = 0.1
lead_max = 0.05
[door]
hinge_side = "right"
grip_from_hinge = 0.79
grip_standoff = 0.08
grip_fraction = 0.7
lever_radius = 0.012
[drive]
v_max = 0.3
w_max = 0.4
k_position = 0.8
k_heading = 1.5
k_lateral = 1.0
turn_tolerance = 0.03
position_tolerance = 0.015
[[state]]
name = "s"
fixture = {fixture}
map = "{map}"
platform = {platform}
hand = "open"
[[state.transition]]
to = "end"
when = {when}
[[state.transition]]
to = "end"
when = {{ after = 1000.0 }}
[[state]]
name = "end"
fixture = {{ kind = "hold" }}
platform = {{ kind = "stop" }}
hand = "open"
end = "success"
"#
    )
}

/// The door of the scene: hinge at (3.05, −0.3), leaf along +y, push toward +x.
pub fn door() -> edan_control::perception::DoorFrames {
    let (x, y, z) = (nalgebra::Vector3::x(), nalgebra::Vector3::y(), nalgebra::Vector3::z());
    let rot = nalgebra::Matrix3::from_columns(&[y, x, -z]);
    let door = edan_model::Se3::new(rot, nalgebra::Vector3::new(3.05, -0.3, 0.0));
    let grip = nalgebra::Vector3::new(2.97, 0.489, 0.95);
    edan_control::perception::DoorFrames { door, grip, pivot: grip + y * 0.091 }
}
