//! The true robot when it is not the controller's model (`[plant]` in a scene): the
//! differences a real EDAN has from its URDF and data sheets, each a value or a range drawn
//! per run from a seed. The controller never reads this table (it has its URDF and its
//! configuration); the simulator builds its robot with the drawn values:
//!
//! - arm links (every body an arm joint carries, the hand with its link): mass and rotational
//!   inertia scaled, centre of mass moved; a payload in the hand (a point mass at the TCP);
//! - arm joints: Coulomb and viscous friction scaled; the torque sensors' offset and scale;
//! - platform: each drive wheel's rolling radius scaled on its own (unequal tyres turn the
//!   chair as it drives straight), the contact track scaled; the power module's gains
//!   (low and high speed) and ramps scaled, and its programmed input map (deadband, shaping,
//!   full-scale speeds, turn reduction) other than the configuration's `[hardware.chair_map]`.
//!
//! Without a `[plant]` table every value is nominal and the run is the one it always was
//! (nothing is drawn: the other noise streams are untouched).

use crate::error::{Result, SimError};
use serde::{Deserialize, Serialize};

/// A plant parameter: one value, or `[lo, hi]` drawn uniformly per run.
#[derive(Clone, Copy, Debug, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum Spread {
    /// This value.
    Value(f64),
    /// Uniform in `[lo, hi]`.
    Range([f64; 2]),
}

impl Spread {
    fn bounds(&self) -> [f64; 2] {
        match *self {
            Spread::Value(v) => [v, v],
            Spread::Range(r) => r,
        }
    }
    fn is_nominal(&self, nominal: f64) -> bool {
        self.bounds() == [nominal, nominal]
    }
    fn draw(&self, rng: &mut crate::rng::SimRng) -> f64 {
        let [lo, hi] = self.bounds();
        if lo == hi { lo } else { lo + (hi - lo) * rng.uniform() }
    }
}

/// `[plant]`: how the simulated robot differs from its URDF and the configuration's data.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Seed of the draws (default: the scene's `sim.seed`, so each seed of a sweep is another
    /// robot).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Each arm link's mass over the URDF's (its inertia scales with it).
    pub link_mass_scale: Spread,
    /// Each arm link's rotational inertia about its centre of mass, over the URDF's (on top
    /// of the mass scale).
    pub link_inertia_scale: Spread,
    /// Each arm link's centre of mass moved by up to this along each axis, m.
    pub link_com_shift: f64,
    /// A mass held in the hand at the TCP, kg.
    pub payload: Spread,
    /// Each arm joint's Coulomb friction over `robot.joint_friction`.
    pub joint_friction_scale: Spread,
    /// Each arm joint's viscous friction over `robot.joint_viscous`.
    pub joint_viscous_scale: Spread,
    /// Each torque sensor's offset, up to ± this, N·m.
    pub torque_offset: f64,
    /// Each torque sensor's gain.
    pub torque_scale: Spread,
    /// Each drive wheel's rolling radius over its nominal (on top of
    /// `tyres.rolling_radius_scale`), drawn for right and left on their own.
    pub wheel_radius_scale: Spread,
    /// The track (distance between the drive wheels' contacts) over the URDF's.
    pub track_scale: Spread,
    /// The power module's wheel-loop gains (`gain_low`, `gain_high`), each over the scene's.
    pub power_gain_scale: Spread,
    /// The power module's ramps (`accel`, `decel`, `turn_accel`, `turn_decel`), each over
    /// the scene's.
    pub power_ramp_scale: Spread,
    /// The power module's deadband over the scene's input map.
    pub chair_deadband_scale: Spread,
    /// Its shaping exponent over the scene's.
    pub chair_shaping_scale: Spread,
    /// Its full-scale forward, reverse and turn speeds, each over the scene's.
    pub chair_speed_scale: Spread,
    /// Its turn reduction at speed (`turn_at_max_speed`) over the scene's, at most 1.
    pub chair_turn_reduction_scale: Spread,
}

impl Default for PlantConfig {
    fn default() -> Self {
        PlantConfig {
            seed: None,
            link_mass_scale: Spread::Value(1.0),
            link_inertia_scale: Spread::Value(1.0),
            link_com_shift: 0.0,
            payload: Spread::Value(0.0),
            joint_friction_scale: Spread::Value(1.0),
            joint_viscous_scale: Spread::Value(1.0),
            torque_offset: 0.0,
            torque_scale: Spread::Value(1.0),
            wheel_radius_scale: Spread::Value(1.0),
            track_scale: Spread::Value(1.0),
            power_gain_scale: Spread::Value(1.0),
            power_ramp_scale: Spread::Value(1.0),
            chair_deadband_scale: Spread::Value(1.0),
            chair_shaping_scale: Spread::Value(1.0),
            chair_speed_scale: Spread::Value(1.0),
            chair_turn_reduction_scale: Spread::Value(1.0),
        }
    }
}

impl PlantConfig {
    /// The spread of a robot as built, for sweeps over plants (`edan sweep`): where each
    /// range comes from is said at its value.
    pub fn typical() -> PlantConfig {
        PlantConfig {
            seed: None,
            // CAD masses against weighed links: a few per cent to 10 % (cables, screws,
            // electronics the model lumps); the issue asks for ±10 %.
            link_mass_scale: Spread::Range([0.9, 1.1]),
            link_inertia_scale: Spread::Range([0.8, 1.2]),
            // Centres of mass of identified LWR links differ from CAD by around a centimetre.
            link_com_shift: 0.01,
            // Something light in the hand the model does not know (a cup, a phone).
            payload: Spread::Range([0.0, 0.3]),
            // Harmonic-drive friction changes with temperature and wear by tens of per cent.
            joint_friction_scale: Spread::Range([0.6, 1.4]),
            joint_viscous_scale: Spread::Range([0.6, 1.4]),
            // Strain-gauge joint torque sensors: offset drift of a few tenths of N·m, gain
            // within a few per cent after factory calibration.
            torque_offset: 0.2,
            torque_scale: Spread::Range([0.97, 1.03]),
            // Pneumatic tyres: pressure and load change the rolling radius by up to about 1 %,
            // and the two tyres of one chair differ.
            wheel_radius_scale: Spread::Range([0.99, 1.01]),
            // The contact patches' distance moves with tyre deflection and camber: ±1 %.
            track_scale: Spread::Range([0.99, 1.01]),
            // An R-net's speed and acceleration programming differ between chairs and after
            // a dealer's adjustment: ±15 % on the loop gains, ±20 % on the ramps.
            power_gain_scale: Spread::Range([0.85, 1.15]),
            power_ramp_scale: Spread::Range([0.8, 1.2]),
            // The R-net's programme (the dealer's or the therapist's: deadband, the shaping of
            // the curve, the full-scale speeds and the turn at speed are set per user), so the
            // configuration's copy of it is off unless measured (`edan calibrate chair`):
            // the deadband between 5 % and 12 % of deflection, the curve's exponent and the
            // speeds ±15 %, the turn left at speed ±20 %.
            chair_deadband_scale: Spread::Range([0.6, 1.5]),
            chair_shaping_scale: Spread::Range([0.85, 1.15]),
            chair_speed_scale: Spread::Range([0.85, 1.15]),
            chair_turn_reduction_scale: Spread::Range([0.8, 1.2]),
        }
    }

    /// Whether every value is nominal (the plant is the model).
    pub fn is_nominal(&self) -> bool {
        self.link_mass_scale.is_nominal(1.0)
            && self.link_inertia_scale.is_nominal(1.0)
            && self.link_com_shift == 0.0
            && self.payload.is_nominal(0.0)
            && self.joint_friction_scale.is_nominal(1.0)
            && self.joint_viscous_scale.is_nominal(1.0)
            && self.torque_offset == 0.0
            && self.torque_scale.is_nominal(1.0)
            && self.wheel_radius_scale.is_nominal(1.0)
            && self.track_scale.is_nominal(1.0)
            && self.power_gain_scale.is_nominal(1.0)
            && self.power_ramp_scale.is_nominal(1.0)
            && self.chair_deadband_scale.is_nominal(1.0)
            && self.chair_shaping_scale.is_nominal(1.0)
            && self.chair_speed_scale.is_nominal(1.0)
            && self.chair_turn_reduction_scale.is_nominal(1.0)
    }

    /// Check every value; errors name the scene file and the key.
    pub fn validate(&self, name: &str) -> Result<()> {
        let bad = |key: &str, value: String, expected: &str| {
            Err(SimError::Invalid { path: name.into(), key: format!("plant.{key}"), value, expected: expected.into() })
        };
        for (key, s, lo, hi) in [
            ("link_mass_scale", self.link_mass_scale, 0.5, 2.0),
            ("link_inertia_scale", self.link_inertia_scale, 0.5, 2.0),
            ("payload", self.payload, 0.0, 5.0),
            ("joint_friction_scale", self.joint_friction_scale, 0.0, 5.0),
            ("joint_viscous_scale", self.joint_viscous_scale, 0.0, 5.0),
            ("torque_scale", self.torque_scale, 0.8, 1.2),
            ("wheel_radius_scale", self.wheel_radius_scale, 0.95, 1.05),
            ("track_scale", self.track_scale, 0.95, 1.05),
            ("power_gain_scale", self.power_gain_scale, 0.5, 2.0),
            ("power_ramp_scale", self.power_ramp_scale, 0.5, 2.0),
            ("chair_deadband_scale", self.chair_deadband_scale, 0.0, 3.0),
            ("chair_shaping_scale", self.chair_shaping_scale, 0.5, 2.0),
            ("chair_speed_scale", self.chair_speed_scale, 0.5, 2.0),
            ("chair_turn_reduction_scale", self.chair_turn_reduction_scale, 0.2, 2.0),
        ] {
            let [a, b] = s.bounds();
            if !(a.is_finite() && b.is_finite() && a <= b && a >= lo && b <= hi) {
                return bad(key, format!("{:?}", s.bounds()), &format!("a value or [lo, hi] with {lo} ≤ lo ≤ hi ≤ {hi}"));
            }
        }
        if !(self.link_com_shift.is_finite() && (0.0..=0.05).contains(&self.link_com_shift)) {
            return bad("link_com_shift", self.link_com_shift.to_string(), "a shift in [0, 0.05] m");
        }
        if !(self.torque_offset.is_finite() && (0.0..=2.0).contains(&self.torque_offset)) {
            return bad("torque_offset", self.torque_offset.to_string(), "an offset bound in [0, 2] N·m");
        }
        Ok(())
    }

    /// Draw one robot with `scene_seed` (unless the table has its own seed).
    pub fn draw(&self, scene_seed: u64) -> Plant {
        if self.is_nominal() {
            return Plant::nominal();
        }
        let mut rng = crate::rng::SimRng::new(self.seed.unwrap_or(scene_seed) ^ 0x9_1a47_0000_0001);
        let mut p = Plant::nominal();
        for k in 0..8 {
            p.link_mass[k] = self.link_mass_scale.draw(&mut rng);
            p.link_inertia[k] = self.link_inertia_scale.draw(&mut rng);
            for a in 0..3 {
                p.link_com[k][a] = self.link_com_shift * (2.0 * rng.uniform() - 1.0);
            }
            p.joint_friction[k] = self.joint_friction_scale.draw(&mut rng);
            p.joint_viscous[k] = self.joint_viscous_scale.draw(&mut rng);
            p.torque_offset[k] = self.torque_offset * (2.0 * rng.uniform() - 1.0);
            p.torque_scale[k] = self.torque_scale.draw(&mut rng);
        }
        p.payload = self.payload.draw(&mut rng);
        p.wheel_radius = [self.wheel_radius_scale.draw(&mut rng), self.wheel_radius_scale.draw(&mut rng)];
        p.track = self.track_scale.draw(&mut rng);
        p.power_gain = [self.power_gain_scale.draw(&mut rng), self.power_gain_scale.draw(&mut rng)];
        for r in &mut p.power_ramp {
            *r = self.power_ramp_scale.draw(&mut rng);
        }
        // Drawn after the others: a plant of an older table keeps its earlier values.
        p.chair_map = [
            self.chair_deadband_scale.draw(&mut rng),
            self.chair_shaping_scale.draw(&mut rng),
            self.chair_speed_scale.draw(&mut rng),
            self.chair_speed_scale.draw(&mut rng),
            self.chair_speed_scale.draw(&mut rng),
            self.chair_turn_reduction_scale.draw(&mut rng),
        ];
        p
    }
}

/// One drawn robot: the factors and offsets the simulator builds with (ground truth: the
/// controller never sees them).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plant {
    /// Mass factor per arm link (A0..A7's bodies).
    pub link_mass: [f64; 8],
    /// Rotational-inertia factor per arm link.
    pub link_inertia: [f64; 8],
    /// Centre-of-mass shift per arm link in its body frame, m.
    pub link_com: [[f64; 3]; 8],
    /// Payload at the TCP, kg.
    pub payload: f64,
    /// Coulomb friction factor per arm joint.
    pub joint_friction: [f64; 8],
    /// Viscous friction factor per arm joint.
    pub joint_viscous: [f64; 8],
    /// Torque sensor offset per joint, N·m.
    pub torque_offset: [f64; 8],
    /// Torque sensor gain per joint.
    pub torque_scale: [f64; 8],
    /// Rolling-radius factor of the right and left drive wheel.
    pub wheel_radius: [f64; 2],
    /// Track factor.
    pub track: f64,
    /// Power module gain factors (low, high).
    pub power_gain: [f64; 2],
    /// Power module ramp factors (accel, decel, turn_accel, turn_decel).
    pub power_ramp: [f64; 4],
    /// Input map factors (deadband, shaping exponent, max_forward, max_reverse, max_turn,
    /// turn_at_max_speed).
    pub chair_map: [f64; 6],
}

impl Plant {
    /// The model itself.
    pub fn nominal() -> Plant {
        Plant {
            link_mass: [1.0; 8],
            link_inertia: [1.0; 8],
            link_com: [[0.0; 3]; 8],
            payload: 0.0,
            joint_friction: [1.0; 8],
            joint_viscous: [1.0; 8],
            torque_offset: [0.0; 8],
            torque_scale: [1.0; 8],
            wheel_radius: [1.0; 2],
            track: 1.0,
            power_gain: [1.0; 2],
            power_ramp: [1.0; 4],
            chair_map: [1.0; 6],
        }
    }

    /// The power module's input map of this plant from the scene's `m`.
    pub fn chair_map(&self, m: &edan_hw::ChairInputMap) -> edan_hw::ChairInputMap {
        let f = self.chair_map;
        edan_hw::ChairInputMap {
            deadband: (m.deadband * f[0]).min(0.45),
            shaping_exponent: m.shaping_exponent * f[1],
            max_forward: m.max_forward * f[2],
            max_reverse: m.max_reverse * f[3],
            max_turn: m.max_turn * f[4],
            turn_at_max_speed: (m.turn_at_max_speed * f[5]).min(1.0),
        }
    }

    /// Apply the arm's inertial differences to the simulator's model: `arm[k]` is the joint
    /// of arm axis k, `ee` the TCP frame (the payload's place).
    pub fn apply_inertias(&self, model: &mut edan_model::Model, arm: &[usize; 8], ee: usize) {
        use edan_model::Inertia;
        for k in 0..8 {
            let j = arm[k];
            let i = model.inertias[j];
            if i.mass <= 0.0 {
                continue;
            }
            let m = i.mass * self.link_mass[k];
            let c = i.com() + nalgebra::Vector3::from(self.link_com[k]);
            let ic = i.i_com() * (self.link_mass[k] * self.link_inertia[k]);
            model.inertias[j] = Inertia::from_com(m, c, ic);
        }
        if self.payload > 0.0 {
            let f = &model.frames[ee];
            let point = Inertia::from_com(self.payload, f.placement.trans, nalgebra::Matrix3::zeros());
            model.inertias[f.parent] = model.inertias[f.parent].add(&point);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_table_is_the_model_and_a_table_draws_within_its_ranges_deterministically() {
        assert_eq!(PlantConfig::default().draw(7), Plant::nominal());
        let t = PlantConfig::typical();
        t.validate("typical").unwrap();
        let (a, b, c) = (t.draw(7), t.draw(7), t.draw(8));
        assert_eq!(a, b);
        assert_ne!(a, c);
        for p in [a, c] {
            assert!(p.link_mass.iter().all(|m| (0.9..=1.1).contains(m)));
            assert!(p.link_com.iter().flatten().all(|x| x.abs() <= 0.01));
            assert!(p.wheel_radius.iter().all(|r| (0.99..=1.01).contains(r)));
            assert!(p.torque_offset.iter().all(|x| x.abs() <= 0.2));
            assert!((0.0..=0.3).contains(&p.payload));
        }
        assert_ne!(a.wheel_radius[0], a.wheel_radius[1], "the two tyres drawn on their own");
    }

    #[test]
    fn bad_values_are_refused_naming_the_key() {
        let mut t = PlantConfig::typical();
        t.wheel_radius_scale = Spread::Range([1.02, 0.98]);
        let e = t.validate("s.toml").unwrap_err().to_string();
        assert!(e.contains("plant.wheel_radius_scale"), "{e}");
        let mut t = PlantConfig::typical();
        t.link_mass_scale = Spread::Value(f64::NAN);
        assert!(t.validate("s.toml").unwrap_err().to_string().contains("plant.link_mass_scale"));
        let mut t = PlantConfig::typical();
        t.link_com_shift = -0.1;
        assert!(t.validate("s.toml").unwrap_err().to_string().contains("plant.link_com_shift"));
    }

    /// The payload and the scaled links change the simulator's model as physics says: the
    /// total mass grows by the mass added, and the arm's gravity torque at the shoulder
    /// grows with the payload times its lever arm (RNEA against the hand-computed moment).
    #[test]
    fn the_drawn_inertias_are_the_physical_ones() {
        let text = std::fs::read_to_string(edan_model::edan::default_urdf_path().unwrap()).unwrap();
        let model = edan_model::Model::from_urdf_str_with(&text, &edan_model::edan::arm_options()).unwrap();
        let arm: [usize; 8] = std::array::from_fn(|k| model.joint_id(edan_model::edan::ARM_JOINTS[k]).unwrap());
        let ee = model.frame_id(edan_model::edan::FRAME_EE).unwrap();
        let mut p = Plant::nominal();
        p.payload = 0.5;
        p.link_mass[3] = 1.1;
        let mut m2 = model.clone();
        p.apply_inertias(&mut m2, &arm, ee);
        let m3 = model.inertias[arm[3]].mass;
        assert!((m2.total_mass() - model.total_mass() - 0.5 - 0.1 * m3).abs() < 1e-12);
        // Payload alone: the gravity torque difference at every joint is J_eeᵀ (0, 0, m g).
        let mut p = Plant::nominal();
        p.payload = 0.5;
        let mut mp = model.clone();
        p.apply_inertias(&mut mp, &arm, ee);
        let q: Vec<f64> = (0..model.nv()).map(|i| 0.3 * ((i as f64) * 1.7).sin()).collect();
        let zero = vec![0.0; model.nv()];
        let mut d0 = edan_model::Data::new(&model);
        let mut d1 = edan_model::Data::new(&mp);
        let g0 = edan_model::rnea(&model, &mut d0, &q, &zero, &zero).clone();
        let g1 = edan_model::rnea(&mp, &mut d1, &q, &zero, &zero).clone();
        edan_model::forward_kinematics(&model, &mut d0, &q);
        let x_ee = edan_model::update_frame_placement(&model, &mut d0, ee);
        let g = edan_model::urdf::STANDARD_GRAVITY;
        // Finite differences of the payload's potential energy m g z(q) give its torque.
        for i in 0..model.nv() {
            let mut qp = q.clone();
            qp[i] += 1e-6;
            let mut d = edan_model::Data::new(&model);
            edan_model::forward_kinematics(&model, &mut d, &qp);
            let zp = edan_model::update_frame_placement(&model, &mut d, ee).trans.z;
            let tau = 0.5 * g * (zp - x_ee.trans.z) / 1e-6;
            assert!((g1[i] - g0[i] - tau).abs() < 1e-5, "joint {i}: {} vs {tau}", g1[i] - g0[i]);
        }
    }
}
