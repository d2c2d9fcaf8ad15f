//! Scene files (`assets/scenes/*.toml`): the room, the door, the robot's start, and the
//! parameters of the simulated hardware. Unknown keys are errors; every value is checked,
//! and errors name the file and the dotted key.

use crate::error::{Result, SimError};
use edan_hw::{AnalogPortConfig, EncoderConfig};
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A whole scene.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Simulation settings.
    #[serde(default)]
    pub sim: SimConfig,
    /// The robot.
    #[serde(default)]
    pub robot: RobotConfig,
    /// Tyre–floor contact.
    #[serde(default)]
    pub tyres: TyreConfig,
    /// The chair's power module behind the analog port.
    #[serde(default)]
    pub power_module: PowerModuleConfig,
    /// The analog port's voltages.
    #[serde(default)]
    pub analog_port: AnalogPortConfig,
    /// Wheel encoders.
    #[serde(default)]
    pub encoders: EncoderConfig,
    /// Compliant contact between the robot and the world, per material.
    #[serde(default)]
    pub contact: ContactConfig,
    /// The hand's hold on the lever.
    #[serde(default)]
    pub grasp: GraspConfig,
    /// Walls of the room.
    #[serde(default)]
    pub walls: Vec<WallConfig>,
    /// The door, if any.
    pub door: Option<DoorConfig>,
    /// The depth camera.
    #[serde(default)]
    pub camera: CameraConfig,
    /// The person in the seat.
    #[serde(default)]
    pub user: UserConfig,
    /// How the true robot differs from its model (nominal without the table).
    #[serde(default)]
    pub plant: crate::plant::PlantConfig,
    /// Directory of the scene file (for relative paths); set by the loader.
    #[serde(skip)]
    pub dir: PathBuf,
}

/// A contact material: the lumped stiffness of its surface at a contact, its Hunt–Crossley
/// dissipation and its friction coefficient.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Material {
    /// Contact stiffness, N/m.
    pub stiffness: f64,
    /// Hunt–Crossley dissipation `c`, s/m (restitution `e ≈ 1 − ⅔ c v` at impact speed `v`).
    pub dissipation: f64,
    /// Coulomb friction coefficient.
    pub friction: f64,
}

const fn mat(stiffness: f64, dissipation: f64, friction: f64) -> Material {
    Material { stiffness, dissipation, friction }
}

/// Robot–world contact materials (a pair's stiffness is the two in series).
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ContactConfig {
    /// Walls and door frame (plaster on masonry: effectively rigid next to the robot's own
    /// compliance).
    pub wall: Material,
    /// The door leaf (its edge and face, wood).
    pub door: Material,
    /// The door lever (metal).
    pub lever: Material,
    /// The chair's frame, seat and its padded bumpers.
    pub chair: Material,
    /// The arm's links (aluminium covers on the LWR's structure).
    pub arm: Material,
    /// The hand's silicone pads.
    pub hand: Material,
    /// The tyres (against walls and door; the floor is the tyre model's).
    pub tyre: Material,
    /// The seated person (clothing over soft tissue: 25 N/mm, the chest's effective spring
    /// constant of ISO/TS 15066, Table A.2; the most compliant region the arm can reach).
    pub user: Material,
    /// Slip speed of the regularized Coulomb friction, m/s (below it friction is viscous).
    pub slip_velocity: f64,
}

impl Default for ContactConfig {
    fn default() -> Self {
        ContactConfig {
            wall: mat(1e6, 0.3, 0.5),
            door: mat(5e5, 0.4, 0.4),
            lever: mat(1e6, 0.3, 0.3),
            chair: mat(1e5, 1.0, 0.5),
            arm: mat(2e5, 0.5, 0.3),
            hand: mat(2e4, 1.0, 0.8),
            tyre: mat(1e5, 0.8, 0.8),
            user: mat(2.5e4, 1.0, 0.5),
            slip_velocity: 0.05,
        }
    }
}

/// The hand closing on the lever: a compliant hold within a gripper's envelope.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GraspConfig {
    /// Largest distance from the tcp (the palm's face) to the lever's centre line at which
    /// closing the hand holds the lever, m: 25 mm, the palm within 13 mm of a 24 mm lever's
    /// face, what the fingers' sweep captures.
    pub position_tolerance: f64,
    /// Largest tilt of the hand's approach axis (the tcp's z) out of the plane perpendicular
    /// to the lever at which the fingers still wrap it, degrees (beyond it they close across
    /// the lever's end or edge, not around it).
    pub orientation_tolerance_deg: f64,
    /// Stiffness of the hold (fingers, pads and the hand's wrist compliance), N/m.
    pub stiffness: f64,
    /// Damping of the hold, N·s/m.
    pub damping: f64,
    /// The force at which the lever slips out of the closed hand, N.
    pub breakaway_force: f64,
    /// Rotational stiffness of the hold about the two axes across the lever, N·m/rad: the
    /// closed fingers keep the lever at the angle in the hand at which they caught it (a bar
    /// in a fist turns freely only about its own axis, which the hold leaves free: a round
    /// lever rolls in the fingers).
    pub rotational_stiffness: f64,
    /// Rotational damping of the hold, N·m·s/rad.
    pub rotational_damping: f64,
    /// The torque across the lever at which it turns out of the closed hand, N·m (the
    /// fingers' friction couple: about 100 N of grip on pads of friction 0.8 across a 6 cm
    /// grip gives ≈ 5 N·m). With the default stiffness the hand lets go at ≈ 11° of twist.
    pub breakaway_torque: f64,
    /// The fingers' closing time, s: the hold draws the lever from where the fingers caught
    /// it into the palm over this time (a gripper closes at a finite speed; an instant hold
    /// would snap at the stiffness times the catch offset).
    pub close_time: f64,
    /// The fingers' opening time, s: opened, the hold's force and torque fade to nothing
    /// over this time while the palm takes over the push it carried (a hand's fingers take
    /// 0.2-0.5 s to open; a hold dropped in one step left the wrist with its 4-5 N·m twist
    /// at once, and A7 went past its speed limit within milliseconds). The hand reports
    /// the lever held until they are open.
    pub open_time: f64,
}

impl Default for GraspConfig {
    fn default() -> Self {
        GraspConfig {
            position_tolerance: 0.025,
            orientation_tolerance_deg: 20.0,
            stiffness: 5000.0,
            damping: 30.0,
            breakaway_force: 250.0,
            rotational_stiffness: 25.0,
            rotational_damping: 0.2,
            breakaway_torque: 5.0,
            close_time: 0.3,
            open_time: 0.3,
        }
    }
}

/// Simulation settings.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Physics step, s (the control period; 0.001).
    pub dt: f64,
    /// Seed of every noise source.
    pub seed: u64,
    /// Rapier solver substeps per step for the world's bodies (the door's leaf and lever and
    /// their joints; the robot is integrated by edan-model, see `dynamics`).
    pub solver_iterations: usize,
    /// Projected Gauss–Seidel iterations inside each substep (4–8).
    pub pgs_iterations: usize,
    /// Contact penetration tolerated by the solver, m (Rapier's allowed linear error).
    pub allowed_penetration: f64,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig { dt: 0.001, seed: 1, solver_iterations: 1, pgs_iterations: 4, allowed_penetration: 0.001 }
    }
}

/// The person in the seat: a body of capsules (`edan_model::body::SeatedUser`) in the URDF's
/// seat frame, colliding with the arm.
#[derive(Clone, Copy, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct UserConfig {
    /// Whether someone sits in the chair.
    pub present: bool,
    /// Standing height, m.
    pub stature_m: f64,
    /// Girth factor (1 standard).
    pub girth: f64,
    /// Where the person sits relative to the seat frame (x forward, y left, z up), m.
    pub offset: [f64; 3],
}

impl Default for UserConfig {
    fn default() -> Self {
        UserConfig { present: true, stature_m: 1.75, girth: 1.0, offset: [0.0; 3] }
    }
}

/// The robot in the scene.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RobotConfig {
    /// URDF path, relative to the scene file (default: the packaged EDAN).
    pub urdf: Option<String>,
    /// Start pose of C on the floor: x, y (m), theta (rad).
    pub start: [f64; 3],
    /// Start arm configuration A0..A7, rad.
    pub arm_q: [f64; 8],
    /// Coulomb friction per arm joint, N·m (LWR: 0.5–2).
    pub joint_friction: [f64; 8],
    /// Viscous friction per arm joint, N·m·s/rad.
    pub joint_viscous: [f64; 8],
    /// Joint torque sensor noise, standard deviation, N·m (0.1).
    pub torque_noise_std: f64,
    /// Link-side encoder resolution, degrees (0.01).
    pub encoder_resolution_deg: f64,
    /// Motor-side encoder resolution in link-side degrees (a 14-bit motor encoder behind a
    /// 160:1 gear: 1.4e-4°); the joint velocities are this encoder's differences, filtered.
    pub motor_encoder_resolution_deg: f64,
    /// Rolling resistance of each drive wheel, N·m (Coulomb, in the wheel bearing/motor).
    pub wheel_rolling_resistance: f64,
    /// Friction of the caster swivels, N·m.
    pub caster_swivel_friction: f64,
    /// Drive motor rotor inertia reflected to the wheel (rotor × gear ratio²), kg·m².
    pub wheel_motor_inertia: f64,
    /// Bearing friction of the caster wheels, N·m.
    pub caster_wheel_friction: f64,
}

impl Default for RobotConfig {
    fn default() -> Self {
        RobotConfig {
            urdf: None,
            start: [0.0; 3],
            arm_q: [0.0, 0.0, -0.2, 0.0, 1.9, 0.0, 0.8, 0.0],
            joint_friction: [1.0, 1.0, 0.8, 0.8, 0.5, 0.5, 0.3, 0.3],
            joint_viscous: [0.5; 8],
            torque_noise_std: 0.1,
            encoder_resolution_deg: 0.01,
            motor_encoder_resolution_deg: 360.0 / 16384.0 / 160.0,
            wheel_rolling_resistance: 1.5,
            caster_swivel_friction: 0.3,
            wheel_motor_inertia: 0.3,
            caster_wheel_friction: 0.05,
        }
    }
}

/// Tyre–floor contact.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TyreConfig {
    /// Coulomb friction coefficient tyre–floor (dry indoor floor: 0.7–1.0).
    pub friction: f64,
    /// Effective rolling radius over nominal (pneumatic tyres under load: 0.995–0.999).
    pub rolling_radius_scale: f64,
    /// Longitudinal slip scale of the drive tyres, m/s: slip stiffness is μN over it
    /// (0.05 gives 1–3 % slip at walking pace under the chair's traction forces).
    pub slip_scale: f64,
    /// Lateral slip scale of the drive tyres, m/s.
    pub lateral_slip_scale: f64,
    /// Slip scale of the caster tyres (both directions), m/s.
    pub caster_slip_scale: f64,
    /// Tread stiffness of the drive tyres in their rolling direction, N/m (the brush model
    /// of [`crate::tyre`]; with the relaxation length it gives the longitudinal slip stiffness
    /// `kσ`, 6 kN per unit slip ≈ 6 × the drive wheel's load of about 1 kN, soft beside a car
    /// tyre's 15–25 as a low-pressure 14" tyre is; not measured on a wheelchair tyre). At
    /// standstill a push of F deflects the tread by F/k: a millimetre per 60 N.
    pub stiffness: f64,
    /// Tread stiffness of the drive tyres sideways, N/m (`kσ` = 4 kN/rad ≈ 4 × the load per
    /// radian of slip angle; car tyres have 15–20, bicycle tyres about 10: a soft choice).
    pub lateral_stiffness: f64,
    /// Tread stiffness of the caster tyres (both directions), N/m.
    pub caster_stiffness: f64,
    /// Relaxation length of every tyre, m: how far it rolls for its deflection to follow a
    /// change of slip (of the order of the contact patch's length to the wheel's radius).
    pub relaxation_length: f64,
}

impl Default for TyreConfig {
    fn default() -> Self {
        TyreConfig {
            friction: 0.9,
            rolling_radius_scale: 0.997,
            slip_scale: 0.05,
            lateral_slip_scale: 0.01,
            caster_slip_scale: 0.02,
            stiffness: 60e3,
            lateral_stiffness: 40e3,
            caster_stiffness: 60e3,
            relaxation_length: 0.1,
        }
    }
}

/// The chair's power module: what a Permobil F5's R-net does with the joystick signal.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PowerModuleConfig {
    /// The static input map (deadband, shaping, full-scale speeds, turn reduction),
    /// `[power_module.input_map]`; a key not given keeps its default.
    #[serde(deserialize_with = "input_map_with_defaults")]
    pub input_map: edan_hw::ChairInputMap,
    /// Forward acceleration ramp, m/s².
    pub accel: f64,
    /// Forward deceleration ramp, m/s².
    pub decel: f64,
    /// Yaw acceleration ramp, rad/s².
    pub turn_accel: f64,
    /// Yaw deceleration ramp, rad/s².
    pub turn_decel: f64,
    /// Wheel speed loop gain at standstill, N·m per rad/s.
    pub gain_low: f64,
    /// Wheel speed loop gain at `max_forward`, N·m per rad/s (lower: sluggish at speed).
    pub gain_high: f64,
    /// Motor torque limit per wheel, N·m.
    pub torque_limit: f64,
    /// Deceleration of the fault stop, m/s².
    pub fault_decel: f64,
}

fn input_map_with_defaults<'de, D: serde::Deserializer<'de>>(d: D) -> std::result::Result<edan_hw::ChairInputMap, D::Error> {
    #[derive(Deserialize)]
    #[serde(deny_unknown_fields)]
    struct Partial {
        deadband: Option<f64>,
        shaping_exponent: Option<f64>,
        max_forward: Option<f64>,
        max_reverse: Option<f64>,
        max_turn: Option<f64>,
        turn_at_max_speed: Option<f64>,
    }
    let p = Partial::deserialize(d)?;
    let z = edan_hw::ChairInputMap::default();
    Ok(edan_hw::ChairInputMap {
        deadband: p.deadband.unwrap_or(z.deadband),
        shaping_exponent: p.shaping_exponent.unwrap_or(z.shaping_exponent),
        max_forward: p.max_forward.unwrap_or(z.max_forward),
        max_reverse: p.max_reverse.unwrap_or(z.max_reverse),
        max_turn: p.max_turn.unwrap_or(z.max_turn),
        turn_at_max_speed: p.turn_at_max_speed.unwrap_or(z.turn_at_max_speed),
    })
}

impl Default for PowerModuleConfig {
    fn default() -> Self {
        PowerModuleConfig {
            input_map: edan_hw::ChairInputMap::default(),
            accel: 0.8,
            decel: 1.2,
            turn_accel: 2.0,
            turn_decel: 3.0,
            gain_low: 40.0,
            gain_high: 12.0,
            torque_limit: 60.0,
            fault_decel: 2.5,
        }
    }
}

/// A wall: an axis-aligned box.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallConfig {
    /// Centre, m.
    pub center: [f64; 3],
    /// Full size, m (along the wall's own x, y, z).
    pub size: [f64; 3],
    /// Rotation about the vertical, rad.
    #[serde(default)]
    pub yaw: f64,
}

fn default_closer_damping() -> f64 {
    30.0
}

/// The door: a leaf on a hinge with friction, a lever handle with a return spring, a latch,
/// an optional closer.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DoorConfig {
    /// Hinge axis position on the floor, m.
    pub hinge: [f64; 2],
    /// Direction from the hinge along the closed leaf (unit-normalized), in the floor plane.
    pub along: [f64; 2],
    /// +1 when the door opens counter-clockwise seen from above, −1 otherwise.
    pub opening_sign: f64,
    /// Clear width, m (0.95).
    pub width: f64,
    /// Height, m.
    pub height: f64,
    /// Thickness, m.
    pub thickness: f64,
    /// Mass, kg (30).
    pub mass: f64,
    /// Largest opening angle, rad.
    pub max_angle: f64,
    /// Hinge friction, N·m (0.5–2).
    pub hinge_friction: f64,
    /// Closer torque near closed, N·m (0 = none; 10–25 typical).
    pub closer_torque: f64,
    /// The closer's hydraulic damping, N·m·s/rad (a real closer takes seconds to close:
    /// 30 closes a 90° door in about 4 s at 15 N·m). Acts only with a closer.
    #[serde(default = "default_closer_damping")]
    pub closer_damping: f64,
    /// Handle height above the floor, m.
    pub handle_height: f64,
    /// Handle distance from the leaf's free edge, m.
    pub handle_inset: f64,
    /// Lever length, m.
    pub handle_length: f64,
    /// Lever travel, degrees (45).
    pub handle_travel_deg: f64,
    /// Lever angle that releases the latch, degrees (30).
    pub latch_release_deg: f64,
    /// Return spring torque of the lever, N·m (≈ 1).
    pub handle_spring: f64,
    /// Return spring rate of the lever beyond its preload, N·m/rad (2: about 20 N at a 13 cm
    /// lever to reach full travel).
    #[serde(default = "default_handle_spring_rate")]
    pub handle_spring_rate: f64,
    /// Mass of the lever, kg.
    #[serde(default = "default_handle_mass")]
    pub handle_mass: f64,
}

fn default_handle_spring_rate() -> f64 {
    2.0
}

fn default_handle_mass() -> f64 {
    0.3
}

/// The depth camera.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Render depth images at all.
    pub enabled: bool,
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// Frame rate, Hz.
    pub rate_hz: f64,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Vertical field of view, degrees.
    pub vfov_deg: f64,
    /// Minimum range, m.
    pub min_range: f64,
    /// Maximum range, m.
    pub max_range: f64,
    /// Range noise standard deviation at 1 m, m (grows with range squared).
    pub noise_at_1m: f64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            enabled: true,
            width: 320,
            height: 240,
            rate_hz: 30.0,
            hfov_deg: 58.0,
            vfov_deg: 45.0,
            min_range: 0.8,
            max_range: 3.5,
            noise_at_1m: 0.003,
        }
    }
}

impl Scene {
    /// Read and validate a scene file.
    pub fn load(path: impl AsRef<Path>) -> Result<Scene> {
        let path = path.as_ref();
        let p = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| SimError::Io { path: p.clone(), source })?;
        let mut scene = Self::parse(&text, &p)?;
        scene.dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok(scene)
    }

    /// Parse and validate scene text; `name` is used in errors.
    pub fn parse(text: &str, name: &str) -> Result<Scene> {
        let scene: Scene = toml::from_str(text).map_err(|e| SimError::Parse { path: name.into(), what: e.to_string() })?;
        scene.validate(name)?;
        Ok(scene)
    }

    /// The URDF this scene uses.
    pub fn urdf_path(&self) -> Result<PathBuf> {
        match &self.robot.urdf {
            Some(u) => Ok(self.dir.join(u)),
            None => edan_model::edan::default_urdf_path().map_err(|e| SimError::Model(e.into())),
        }
    }

    fn validate(&self, name: &str) -> Result<()> {
        let err = |key: &str, value: f64, expected: &str| {
            Err(SimError::Invalid { path: name.into(), key: key.into(), value: format!("{value}"), expected: expected.into() })
        };
        let pos = |key: &str, v: f64| if v.is_finite() && v > 0.0 { Ok(()) } else { err(key, v, "a finite positive number") };
        let nonneg = |key: &str, v: f64| if v.is_finite() && v >= 0.0 { Ok(()) } else { err(key, v, "a finite number ≥ 0") };
        let finite = |key: &str, v: f64| if v.is_finite() { Ok(()) } else { err(key, v, "a finite number") };
        if !(self.sim.dt.is_finite() && self.sim.dt > 0.0 && self.sim.dt <= 0.01) {
            return err("sim.dt", self.sim.dt, "a step in (0, 0.01] s");
        }
        let c = &self.contact;
        for (name, m) in [
            ("wall", c.wall),
            ("door", c.door),
            ("lever", c.lever),
            ("chair", c.chair),
            ("arm", c.arm),
            ("hand", c.hand),
            ("tyre", c.tyre),
            ("user", c.user),
        ] {
            pos(&format!("contact.{name}.stiffness"), m.stiffness)?;
            nonneg(&format!("contact.{name}.dissipation"), m.dissipation)?;
            nonneg(&format!("contact.{name}.friction"), m.friction)?;
        }
        pos("contact.slip_velocity", c.slip_velocity)?;
        self.plant.validate(name)?;
        let u = &self.user;
        for (k, o) in u.offset.iter().enumerate() {
            if !(o.is_finite() && o.abs() <= 0.3) {
                return err(&format!("user.offset[{k}]"), *o, "a shift within ±0.3 m of the seat");
            }
        }
        if let Err(e) = edan_model::body::SeatedUser::new(&edan_model::body::UserSize { stature_m: u.stature_m, girth: u.girth }) {
            return Err(SimError::Invalid {
                path: name.into(),
                key: "user.stature_m".into(),
                value: format!("{} m, girth {}", u.stature_m, u.girth),
                expected: e.to_string(),
            });
        }
        let g = &self.grasp;
        pos("grasp.position_tolerance", g.position_tolerance)?;
        if !(g.orientation_tolerance_deg.is_finite() && g.orientation_tolerance_deg > 0.0 && g.orientation_tolerance_deg <= 90.0) {
            return err("grasp.orientation_tolerance_deg", g.orientation_tolerance_deg, "an angle in (0, 90] degrees");
        }
        pos("grasp.stiffness", g.stiffness)?;
        nonneg("grasp.damping", g.damping)?;
        pos("grasp.breakaway_force", g.breakaway_force)?;
        pos("grasp.rotational_stiffness", g.rotational_stiffness)?;
        nonneg("grasp.rotational_damping", g.rotational_damping)?;
        pos("grasp.breakaway_torque", g.breakaway_torque)?;
        nonneg("grasp.close_time", g.close_time)?;
        nonneg("grasp.open_time", g.open_time)?;
        if !(1..=64).contains(&self.sim.solver_iterations) {
            return err("sim.solver_iterations", self.sim.solver_iterations as f64, "an iteration count in 1..=64");
        }
        if !(1..=64).contains(&self.sim.pgs_iterations) {
            return err("sim.pgs_iterations", self.sim.pgs_iterations as f64, "an iteration count in 1..=64");
        }
        for (k, v) in self.robot.start.iter().enumerate() {
            finite(&format!("robot.start[{k}]"), *v)?;
        }
        for k in 0..8 {
            finite(&format!("robot.arm_q[{k}]"), self.robot.arm_q[k])?;
            nonneg(&format!("robot.joint_friction[{k}]"), self.robot.joint_friction[k])?;
            nonneg(&format!("robot.joint_viscous[{k}]"), self.robot.joint_viscous[k])?;
        }
        nonneg("robot.torque_noise_std", self.robot.torque_noise_std)?;
        nonneg("robot.encoder_resolution_deg", self.robot.encoder_resolution_deg)?;
        nonneg("robot.motor_encoder_resolution_deg", self.robot.motor_encoder_resolution_deg)?;
        nonneg("robot.wheel_rolling_resistance", self.robot.wheel_rolling_resistance)?;
        nonneg("robot.caster_swivel_friction", self.robot.caster_swivel_friction)?;
        nonneg("robot.wheel_motor_inertia", self.robot.wheel_motor_inertia)?;
        nonneg("robot.caster_wheel_friction", self.robot.caster_wheel_friction)?;
        pos("tyres.friction", self.tyres.friction)?;
        pos("tyres.slip_scale", self.tyres.slip_scale)?;
        pos("tyres.lateral_slip_scale", self.tyres.lateral_slip_scale)?;
        pos("tyres.caster_slip_scale", self.tyres.caster_slip_scale)?;
        nonneg("tyres.stiffness", self.tyres.stiffness)?;
        nonneg("tyres.lateral_stiffness", self.tyres.lateral_stiffness)?;
        nonneg("tyres.caster_stiffness", self.tyres.caster_stiffness)?;
        pos("tyres.relaxation_length", self.tyres.relaxation_length)?;
        if !(self.tyres.rolling_radius_scale > 0.9 && self.tyres.rolling_radius_scale <= 1.1) {
            return err("tyres.rolling_radius_scale", self.tyres.rolling_radius_scale, "a ratio in (0.9, 1.1]");
        }
        let pm = &self.power_module;
        if let Err(edan_hw::HwError::Config { key, value, expected, .. }) = pm.input_map.validate() {
            return err(&format!("power_module.input_map.{key}"), value, expected);
        }
        for (k, v) in [
            ("power_module.accel", pm.accel),
            ("power_module.decel", pm.decel),
            ("power_module.turn_accel", pm.turn_accel),
            ("power_module.turn_decel", pm.turn_decel),
            ("power_module.gain_low", pm.gain_low),
            ("power_module.gain_high", pm.gain_high),
            ("power_module.torque_limit", pm.torque_limit),
            ("power_module.fault_decel", pm.fault_decel),
        ] {
            pos(k, v)?;
        }
        self.analog_port.validate().map_err(|e| SimError::Invalid {
            path: name.into(),
            key: "analog_port".into(),
            value: String::new(),
            expected: e.to_string(),
        })?;
        if self.encoders.counts_per_rev == 0 {
            return err("encoders.counts_per_rev", 0.0, "a positive count");
        }
        for k in 0..2 {
            if self.encoders.sign[k] != 1 && self.encoders.sign[k] != -1 {
                return err(&format!("encoders.sign[{k}]"), self.encoders.sign[k] as f64, "+1 or -1");
            }
        }
        for (i, w) in self.walls.iter().enumerate() {
            for k in 0..3 {
                finite(&format!("walls[{i}].center[{k}]"), w.center[k])?;
                pos(&format!("walls[{i}].size[{k}]"), w.size[k])?;
            }
            finite(&format!("walls[{i}].yaw"), w.yaw)?;
        }
        if let Some(d) = &self.door {
            for (k, v) in [
                ("door.width", d.width),
                ("door.height", d.height),
                ("door.thickness", d.thickness),
                ("door.mass", d.mass),
                ("door.max_angle", d.max_angle),
                ("door.handle_height", d.handle_height),
                ("door.handle_inset", d.handle_inset),
                ("door.handle_length", d.handle_length),
                ("door.handle_travel_deg", d.handle_travel_deg),
                ("door.latch_release_deg", d.latch_release_deg),
            ] {
                pos(k, v)?;
            }
            nonneg("door.hinge_friction", d.hinge_friction)?;
            nonneg("door.closer_torque", d.closer_torque)?;
            nonneg("door.closer_damping", d.closer_damping)?;
            nonneg("door.handle_spring", d.handle_spring)?;
            nonneg("door.handle_spring_rate", d.handle_spring_rate)?;
            pos("door.handle_mass", d.handle_mass)?;
            finite("door.hinge[0]", d.hinge[0])?;
            finite("door.hinge[1]", d.hinge[1])?;
            let n = d.along[0].hypot(d.along[1]);
            if !(n.is_finite() && n > 1e-9) {
                return err("door.along", n, "a non-zero direction");
            }
            if d.opening_sign != 1.0 && d.opening_sign != -1.0 {
                return err("door.opening_sign", d.opening_sign, "+1 or -1");
            }
            if d.latch_release_deg >= d.handle_travel_deg {
                return err("door.latch_release_deg", d.latch_release_deg, "less than door.handle_travel_deg");
            }
            if d.handle_inset >= d.width {
                return err("door.handle_inset", d.handle_inset, "less than door.width");
            }
        }
        let c = &self.camera;
        if c.width == 0 || c.height == 0 || (c.width as usize) * (c.height as usize) > edan_hw::DEPTH_MAX_PIXELS {
            return err("camera.width", c.width as f64, "an image of at most 640×480 pixels");
        }
        for (k, v) in [("camera.rate_hz", c.rate_hz), ("camera.min_range", c.min_range), ("camera.max_range", c.max_range)] {
            pos(k, v)?;
        }
        if !(c.hfov_deg > 0.0 && c.hfov_deg < 170.0) {
            return err("camera.hfov_deg", c.hfov_deg, "an angle in (0, 170) degrees");
        }
        if !(c.vfov_deg > 0.0 && c.vfov_deg < 170.0) {
            return err("camera.vfov_deg", c.vfov_deg, "an angle in (0, 170) degrees");
        }
        if c.min_range >= c.max_range {
            return err("camera.min_range", c.min_range, "less than camera.max_range");
        }
        nonneg("camera.noise_at_1m", c.noise_at_1m)?;
        Ok(())
    }
}
