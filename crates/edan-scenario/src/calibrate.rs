//! Calibrating the odometry of a chair, as a person does it on a new chair with a tape
//! measure and two marks on the floor (UMBmark's idea [Borenstein & Feng 1996], reduced to
//! the two runs the differential-drive model needs):
//!
//! 1. **Straight run.** Drive straight ahead some metres in manual-base mode. Read the
//!    odometry's distance `D` and heading change `Δθ̂` (`edan status`); measure on the floor
//!    the distance `x` along the start heading and the lateral offset `y` of the chair's
//!    reference point. The chair drove an arc: its true heading changed by `Δθ = 2 atan2(y, x)`
//!    and it covered the arc on the chord `√(x² + y²)`: `d = √(x² + y²) (Δθ/2) / sin(Δθ/2)`.
//!    The mean tyre radius error is `d / D`, the difference between the tyres
//!    `(Δθ − Δθ̂) l / D` (`l` the track): with `a_r, a_l` the true over the assumed radii,
//!    `d = D (a_r + a_l)/2` and `Δθ − Δθ̂ = D (a_r − a_l)/l` to first order (Eq. (6):
//!    `ω = r (φ̇₁ − φ̇₂)/l`, wheel 1 the right one).
//! 2. **Turn on the spot.** With the radii corrected, turn on the spot a few turns. Read the
//!    odometry's angle `θ̂`; count the turns and measure the final heading on the floor: `θ`.
//!    Then the true track over the assumed one is `θ̂ / θ`.
//!
//! [`from_measures`] does the arithmetic (what `edan calibrate odometry` with measured
//! values runs); [`calibrate_in_sim`] drives both runs on the simulated chair and takes the
//! "tape measure" from the simulator's final pose only (what a person reads off the floor;
//! nothing else of the world reaches the calibration).

use crate::scenario::{self, LoadedScenario, RunOutput, SimLocation};
use edan_runtime::config::OdometryCalibration;

/// One run's readings: the odometry's and the floor's (true) final pose relative to the start
/// pose, in the start frame: forward, left (m), heading change (rad, not wrapped: whole turns
/// count).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Measure {
    /// Odometry: x, y, θ.
    pub odometry: [f64; 3],
    /// Measured on the floor: x, y, θ.
    pub floor: [f64; 3],
}

/// Why a calibration could not be computed.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// A reading cannot come from such a run.
    #[error("{0}")]
    Reading(String),
    /// The result is not a chair within 10 % of its URDF.
    #[error("the calibration {0:?} is more than 10 % from the URDF: check the measurements")]
    Implausible(OdometryCalibration),
    /// A drive failed.
    #[error("{0}")]
    Run(#[from] crate::Error),
}

fn reading(what: &str) -> CalibrationError {
    CalibrationError::Reading(what.to_string())
}

fn plausible(cal: OdometryCalibration) -> Result<OdometryCalibration, CalibrationError> {
    if cal.is_plausible() { Ok(cal) } else { Err(CalibrationError::Implausible(cal)) }
}

/// The true over the assumed rolling radius of the right and left tyre, from a straight run
/// (step 1); `track` is the track the controller assumes, m.
pub fn radius_factors(straight: &Measure, track: f64) -> Result<[f64; 2], CalibrationError> {
    let d_odo = straight.odometry[0].hypot(straight.odometry[1]);
    let d_floor = straight.floor[0].hypot(straight.floor[1]);
    if !(d_odo.is_finite() && d_floor.is_finite() && straight.floor[1].is_finite() && straight.odometry[2].is_finite())
        || d_odo < 1.0
        || d_floor < 1.0
    {
        return Err(reading("straight run: drive at least 1 m (the odometry's and the floor's distance must both be ≥ 1 m)"));
    }
    if straight.floor[1].abs() > 0.2 * d_floor || straight.odometry[2].abs() > 0.2 {
        return Err(reading(
            "straight run: the chair turned (a lateral offset above 20 % of the distance, or the odometry's heading changed by more than 0.2 rad)",
        ));
    }
    let heading = 2.0 * straight.floor[1].atan2(straight.floor[0]);
    // The arc's length from its chord: d·(Δθ/2)/sin(Δθ/2) (1 % between the tyres over 5 m
    // bends the path enough for the chord to be 4e-4 short).
    let half = 0.5 * heading;
    let arc = if half.abs() < 1e-6 { d_floor } else { d_floor * half / half.sin() };
    let mean = arc / d_odo;
    let diff = (heading - straight.odometry[2]) * track / d_odo;
    // Δθ − Δθ̂ = D (a_r − a_l) / l: a larger right tyre turns the chair left.
    Ok([mean + 0.5 * diff, mean - 0.5 * diff])
}

/// The true over the assumed track, from a turn on the spot (step 2) driven with radii whose
/// mean error is `radius_mean` (1 when they were already corrected).
pub fn track_factor(spin: &Measure, radius_mean: f64) -> Result<f64, CalibrationError> {
    let (odo, floor) = (spin.odometry[2], spin.floor[2]);
    if !(odo.is_finite() && floor.is_finite() && odo.abs() >= std::f64::consts::PI && floor.abs() >= std::f64::consts::PI) {
        return Err(reading("turn on the spot: turn at least half a turn (both angles ≥ 180°)"));
    }
    if odo.signum() != floor.signum() {
        return Err(reading("turn on the spot: the odometry and the floor turned opposite ways"));
    }
    // On the spot both tyres roll the same distance: the odometry's angle with the true
    // radii is its angle times their mean factor.
    Ok(odo * radius_mean / floor)
}

/// The calibration from a straight run and a turn on the spot, both driven with the
/// calibration `current` in use (the identity on a new chair); `track` is the track the
/// controller assumes, m.
pub fn from_measures(
    current: &OdometryCalibration,
    straight: &Measure,
    spin: &Measure,
    track: f64,
) -> Result<OdometryCalibration, CalibrationError> {
    let [a_r, a_l] = radius_factors(straight, track)?;
    let t = track_factor(spin, 0.5 * (a_r + a_l))?;
    plausible(OdometryCalibration {
        wheel_radius_scale: [current.wheel_radius_scale[0] * a_r, current.wheel_radius_scale[1] * a_l],
        track_scale: current.track_scale * t,
    })
}

/// One calibration run as the controller and the person saw it: the wheel angles of every
/// tick (decoded from the encoder counts, as the controller decodes them) and the readings.
#[derive(Clone, Debug)]
pub struct Drive {
    /// The readings.
    pub measure: Measure,
    /// Wheel angles φ1 (right), φ2 (left) of every tick, rad.
    pub phi: Vec<[f64; 2]>,
}

/// Drive `axes` (the 3D input in manual-base mode) for `secs` on `sc`'s scene and robot with
/// its configuration, and read the final poses.
pub fn drive(sc: &LoadedScenario, axes: [f64; 3], secs: f64, seed: Option<u64>) -> Result<Drive, CalibrationError> {
    let text = format!(
        "name = \"calibrate\"\ndescription = \"a calibration run\"\nscene = \"unused.toml\"\nduration = {}\n\
         [[script]]\nat = 0.2\nmode = \"manual-base\"\n[[script]]\nat = 0.5\naxes = [{}, {}, {}]\n[[script]]\nat = {}\naxes = [0.0, 0.0, 0.0]\n",
        secs + 3.0,
        axes[0],
        axes[1],
        axes[2],
        secs + 0.5
    );
    let run = LoadedScenario::with_script(sc, &text)?;
    let mut decoder = edan_hw::units::EncoderDecoder::new(sc.config.hardware.encoders);
    let mut phi = Vec::new();
    let mut first: Option<([f64; 3], [f64; 3])> = None;
    let mut last = ([0.0; 3], [0.0; 3]);
    let mut unwrap = [0.0f64; 2];
    let mut prev = [0.0f64; 2];
    scenario::run_observed(&run, seed, RunOutput::default(), &SimLocation::InProcess, &mut |_| {}, &mut |_, ex| {
        let Some(g) = ex.last.truth.as_ref() else { return };
        let odo = ex.ctl.state.chair_pose;
        let floor = g.chair;
        phi.push(decoder.update(ex.last.sensor.encoders.counts));
        match first {
            None => {
                first = Some((odo, floor));
                prev = [odo[2], floor[2]];
            }
            Some(_) => {
                for (k, th) in [odo[2], floor[2]].into_iter().enumerate() {
                    unwrap[k] += edan_model::wrap_angle(th - prev[k]);
                    prev[k] = th;
                }
            }
        }
        last = (odo, floor);
    })?;
    let Some((o0, f0)) = first else {
        return Err(CalibrationError::Reading("the simulator gave no pose to measure".into()));
    };
    let rel = |p0: [f64; 3], p1: [f64; 3], dth: f64| {
        let (s, c) = p0[2].sin_cos();
        let (dx, dy) = (p1[0] - p0[0], p1[1] - p0[1]);
        [c * dx + s * dy, -s * dx + c * dy, dth]
    };
    Ok(Drive { measure: Measure { odometry: rel(o0, last.0, unwrap[0]), floor: rel(f0, last.1, unwrap[1]) }, phi })
}

/// The odometry's end pose of a run's wheel angles (Eq. (6), as the controller integrates
/// it) with the calibration `c` on the URDF's platform `base`, from the start pose 0.
pub fn replay_odometry(base: &edan_model::platform::PlatformParams, c: &OdometryCalibration, phi: &[[f64; 2]], dt: f64) -> [f64; 3] {
    let mut p = *base;
    p.track *= c.track_scale;
    let mut o = edan_model::platform::Odometry::new(p, [0.0; 3], [0.0; 2]);
    for f in phi {
        o.update(f[0] * c.wheel_radius_scale[0], f[1] * c.wheel_radius_scale[1], dt);
    }
    o.xi()
}

/// The calibration that makes the odometry of the recorded wheel angles end where the floor
/// says each run ended, in the least-squares sense (Gauss–Newton on the three factors; the
/// heading weighted 1 m per radian): what the first-order formulas of [`from_measures`]
/// approximate, with every run's slip and path in it.
pub fn fit(base: &edan_model::platform::PlatformParams, drives: &[Drive], dt: f64) -> Result<OdometryCalibration, CalibrationError> {
    let residual = |x: &[f64; 3]| -> Vec<f64> {
        let c = OdometryCalibration { wheel_radius_scale: [x[0], x[1]], track_scale: x[2] };
        let mut r = Vec::with_capacity(3 * drives.len());
        for d in drives {
            let o = replay_odometry(base, &c, &d.phi, dt);
            let f = d.measure.floor;
            r.extend([o[0] - f[0], o[1] - f[1], o[2] - f[2]]);
        }
        r
    };
    let mut x = [1.0, 1.0, 1.0];
    for _ in 0..12 {
        let r0 = residual(&x);
        let mut jac = nalgebra::DMatrix::<f64>::zeros(r0.len(), 3);
        for k in 0..3 {
            let mut xp = x;
            xp[k] += 1e-6;
            let rp = residual(&xp);
            for i in 0..r0.len() {
                jac[(i, k)] = (rp[i] - r0[i]) / 1e-6;
            }
        }
        let r = nalgebra::DVector::from_vec(r0);
        let step = (jac.transpose() * &jac).lu().solve(&(-(jac.transpose() * r)));
        let Some(step) = step else { return Err(reading("the runs do not determine the calibration (drive straight and turn)")) };
        for k in 0..3 {
            x[k] += step[k];
        }
        if step.norm() < 1e-10 {
            break;
        }
    }
    plausible(OdometryCalibration { wheel_radius_scale: [x[0], x[1]], track_scale: x[2] })
}

/// Calibrate the odometry of `sc`'s simulated chair (its scene's plant): five runs in
/// manual-base mode — straight ahead, a turn on the spot each way (about two turns), a curve
/// each way — each recorded as the encoders gave it, each end pose read off the floor (the
/// simulator's final pose: what a person measures from marks; nothing else of the world is
/// used), then [`fit`]. Returns the calibration and the runs.
pub fn calibrate_in_sim(sc: &LoadedScenario, seed: Option<u64>) -> Result<(OdometryCalibration, Vec<Drive>), CalibrationError> {
    let ctl = sc.controller()?;
    let mut base = ctl.platform_params();
    base.track /= sc.config.hardware.odometry.track_scale;
    let dt = sc.config.dt();
    let runs =
        [([0.7, 0.0, 0.0], 8.0), ([0.0, 0.6, 0.0], 13.0), ([0.0, -0.6, 0.0], 13.0), ([0.6, 0.5, 0.0], 8.0), ([0.6, -0.45, 0.0], 8.0)];
    let mut drives = Vec::new();
    for (axes, secs) in runs {
        drives.push(drive(sc, axes, secs, seed)?);
    }
    Ok((fit(&base, &drives, dt)?, drives))
}

#[cfg(test)]
mod tests {
    use super::*;
    use edan_model::platform::PlatformParams;

    fn base() -> PlatformParams {
        let c = edan_model::platform::Caster { px: -0.4, py: 0.25, trail: 0.05, radius: 0.1 };
        PlatformParams { wheel_radius: 0.175, track: 0.52, casters: [c, c] }
    }

    /// Wheel angles and the true end pose of a chair whose tyres and track are `truth` times
    /// the model's, rolling without slip at wheel rates `w` (rad/s) for `n` ticks: the true
    /// pose integrates Eq. (6) with the true radii and track (the kinematic oracle).
    fn drive_ideal(truth: &OdometryCalibration, w: [f64; 2], n: usize, dt: f64) -> Drive {
        let b = base();
        let mut phi = vec![[0.0; 2]];
        for k in 1..=n {
            phi.push([w[0] * k as f64 * dt, w[1] * k as f64 * dt]);
        }
        let floor = replay_odometry(&b, truth, &phi, dt);
        let odometry = replay_odometry(&b, &OdometryCalibration::default(), &phi, dt);
        Drive { measure: Measure { odometry, floor }, phi }
    }

    #[test]
    fn the_fit_recovers_a_chair_that_rolls_without_slip() {
        let truth = OdometryCalibration { wheel_radius_scale: [1.006, 0.993], track_scale: 1.012 };
        let dt = 0.001;
        let drives = [
            drive_ideal(&truth, [4.0, 4.0], 6000, dt),
            drive_ideal(&truth, [1.2, -1.2], 9000, dt),
            drive_ideal(&truth, [3.6, 2.0], 5000, dt),
        ];
        let c = fit(&base(), &drives, dt).unwrap();
        for k in 0..2 {
            assert!((c.wheel_radius_scale[k] - truth.wheel_radius_scale[k]).abs() < 1e-7, "{c:?}");
        }
        assert!((c.track_scale - truth.track_scale).abs() < 1e-7, "{c:?}");
        // The by-hand formulas from the straight run and the turn alone, first order: within
        // the square of the errors (1e-4 here).
        let h = from_measures(&Default::default(), &drives[0].measure, &drives[1].measure, base().track).unwrap();
        for k in 0..2 {
            assert!((h.wheel_radius_scale[k] - truth.wheel_radius_scale[k]).abs() < 2e-4, "{h:?}");
        }
        assert!((h.track_scale - truth.track_scale).abs() < 2e-4, "{h:?}");
    }

    #[test]
    fn readings_no_run_can_give_are_refused() {
        let m = |o: [f64; 3], f: [f64; 3]| Measure { odometry: o, floor: f };
        let spin = m([0.0, 0.0, 12.0], [0.0, 0.0, 12.1]);
        let straight = m([5.0, 0.0, 0.0], [5.02, 0.03, f64::NAN]);
        let t = base().track;
        assert!(from_measures(&Default::default(), &straight, &spin, t).is_ok());
        for (s, p, needle) in [
            (m([0.5, 0.0, 0.0], [0.5, 0.0, 0.0]), spin, "at least 1 m"),
            (m([5.0, 0.0, 0.0], [4.0, 2.0, 0.0]), spin, "turned"),
            (straight, m([0.0, 0.0, 1.0], [0.0, 0.0, 1.0]), "half a turn"),
            (straight, m([0.0, 0.0, 12.0], [0.0, 0.0, -12.0]), "opposite"),
            (m([5.0, 0.0, 0.0], [6.0, 0.0, 0.0]), spin, "10 %"),
            (m([f64::NAN, 0.0, 0.0], [5.0, 0.0, 0.0]), spin, "at least 1 m"),
        ] {
            let e = from_measures(&Default::default(), &s, &p, t).unwrap_err().to_string();
            assert!(e.contains(needle), "{needle}: {e}");
        }
    }
}
