//! Identifying the chair's input map, as on a new chair: what its power module (a Permobil
//! R-net) makes of the analog signal — the deadband, the shaping of the curve, the full-scale
//! forward, reverse and turn speeds and the turn left at full speed — which the controller
//! inverts as its velocity feed-forward (`[hardware.chair_map]`, `edan_hw::ChairInputMap`).
//! A dealer programmes these per user, so the configuration's copy is only as good as the
//! last measurement.
//!
//! The procedure holds the analog port at a staircase of levels, open loop (the controller's
//! velocity loop is not running), with the arm braked, and reads the steady speed of each
//! level from the wheel encoders alone (the odometry's wheel radii and track, calibrated
//! first: `edan calibrate odometry`): forward levels, reverse levels, turns on the spot, and
//! a turn at full forward speed. [`fit`] finds the one deadband and shaping exponent of both
//! axes and the three full-scale speeds by least squares; the turn at speed over the same
//! turn level standing gives `turn_at_max_speed`. The power module's own speed loops leave a
//! droop that grows with speed (their gain falls with it); the fitted full-scale speeds are
//! the speeds the chair reaches, which is what the feed-forward needs.
//!
//! By hand a person measures the same with a stopwatch and a tape on a free floor: the chair
//! at full deflection over a timed distance, forward and reverse (`max_forward`,
//! `max_reverse`); timed turns on the spot at full deflection (`max_turn`); the smallest
//! deflection that moves the chair (`deadband`); and the R-net's programming tool shows the
//! shaping. Those values go into `[hardware.chair_map]` directly.

use edan_hw::{AnalogCommand, ArmCommand, ChairInputMap, CommandFrame, GraspCommand, HandCommand, InputFrame, SensorFrame};
use edan_model::platform::PlatformParams;
use edan_runtime::backend::Backend;
use edan_runtime::config::EdanConfig;

/// One held level: the normalized command (forward, turn) and the steady response the
/// encoders measured (forward m/s, yaw rad/s).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Level {
    /// The command, normalized.
    pub u: [f64; 2],
    /// The measured steady forward speed and yaw rate.
    pub eta: [f64; 2],
}

/// Forward levels (ascending: each speeds the chair up on its acceleration ramp).
pub const FORWARD: [f64; 13] = [0.03, 0.06, 0.09, 0.12, 0.15, 0.18, 0.22, 0.3, 0.4, 0.55, 0.7, 0.85, 1.0];
/// Reverse levels.
pub const REVERSE: [f64; 8] = [-0.06, -0.12, -0.18, -0.25, -0.4, -0.6, -0.8, -1.0];
/// Turn levels on the spot (left; the map is symmetric).
pub const TURN: [f64; 10] = [0.06, 0.12, 0.18, 0.25, 0.35, 0.5, 0.6, 0.75, 0.9, 1.0];
/// The turn level held at full forward speed (also one of [`TURN`]).
pub const TURN_AT_SPEED: f64 = 0.6;

/// Why the chair could not be identified.
#[derive(Debug, thiserror::Error)]
pub enum ChairCalibrationError {
    /// The backend failed.
    #[error("the backend failed during the identification: {0}")]
    Backend(#[from] edan_runtime::backend::BackendError),
    /// The simulated chair could not be built.
    #[error("{0}")]
    Run(#[from] crate::Error),
    /// The measurements do not give a map.
    #[error("{0}")]
    Fit(String),
}

/// The backend held at one command for `secs`; the mean forward speed and yaw rate over the
/// last `measure` seconds, from the encoders.
struct Rig<'a, B: Backend> {
    backend: &'a mut B,
    cfg: &'a EdanConfig,
    params: PlatformParams,
    decoder: edan_hw::units::EncoderDecoder,
    sensor: SensorFrame,
    input: InputFrame,
}

impl<B: Backend> Rig<'_, B> {
    fn hold(&mut self, u: [f64; 2], secs: f64, measure: f64) -> Result<[f64; 2], ChairCalibrationError> {
        let dt = self.cfg.dt();
        let n = (secs / dt).round() as usize;
        let m = ((measure / dt).round() as usize).min(n);
        let (volts, _) = self.cfg.hardware.analog_port.command_to_volts(u);
        let scale = self.cfg.hardware.odometry.wheel_radius_scale;
        let mut phi0 = [0.0; 2];
        let mut phi = [0.0; 2];
        for k in 0..n {
            self.backend.read(&mut self.sensor, &mut self.input)?;
            phi = self.decoder.update(self.sensor.encoders.counts);
            if k == n - m {
                phi0 = phi;
            }
            let stamp = self.sensor.stamp;
            let cmd = CommandFrame {
                stamp,
                arm: ArmCommand { stamp, tau: [0.0; edan_hw::ARM_DOF], brake: 1, reserved: [0; 7] },
                analog: AnalogCommand { stamp, volts, inhibit: 0, reserved: [0; 7] },
                hand: HandCommand { stamp, grasp: GraspCommand::Open as u8, reserved: [0; 7] },
            };
            self.backend.write(&cmd)?;
            self.backend.step();
        }
        let t = m.saturating_sub(1).max(1) as f64 * dt;
        let (r, l) = (self.params.wheel_radius, self.params.track * self.cfg.hardware.odometry.track_scale);
        let (wr, wl) = ((phi[0] - phi0[0]) * scale[0] / t, (phi[1] - phi0[1]) * scale[1] / t);
        Ok([0.5 * r * (wr + wl), r * (wr - wl) / l]) // Eq. (6)
    }
}

/// Run the staircase on `backend` (a chair on a free, level floor: it drives about 12 m
/// forward, 4 m back and turns on the spot; the arm braked), with the controller's
/// configuration `cfg` (its analog port, encoders and odometry calibration) and the URDF's
/// platform `params`. Returns every level.
pub fn measure<B: Backend>(backend: &mut B, cfg: &EdanConfig, params: &PlatformParams) -> Result<Vec<Level>, ChairCalibrationError> {
    let mut rig = Rig {
        backend,
        cfg,
        params: *params,
        decoder: edan_hw::units::EncoderDecoder::new(cfg.hardware.encoders),
        sensor: SensorFrame::default(),
        input: InputFrame::default(),
    };
    let mut levels = Vec::new();
    rig.hold([0.0; 2], 1.0, 0.5)?;
    // Each level held until the ramps (≥ 0.5 m/s², ≥ 1.5 rad/s² on a chair of this class) and
    // the wheel loops have settled: 3 s, measured over the last second.
    for u in FORWARD {
        let eta = rig.hold([u, 0.0], 3.0, 1.0)?;
        levels.push(Level { u: [u, 0.0], eta });
    }
    let eta = rig.hold([1.0, TURN_AT_SPEED], 3.0, 1.0)?;
    levels.push(Level { u: [1.0, TURN_AT_SPEED], eta });
    rig.hold([0.0; 2], 3.0, 0.5)?;
    for u in REVERSE {
        let eta = rig.hold([u, 0.0], 3.0, 1.0)?;
        levels.push(Level { u: [u, 0.0], eta });
    }
    rig.hold([0.0; 2], 2.0, 0.5)?;
    for u in TURN {
        let eta = rig.hold([0.0, u], 2.5, 1.0)?;
        levels.push(Level { u: [0.0, u], eta });
    }
    rig.hold([0.0; 2], 2.0, 0.5)?;
    Ok(levels)
}

/// The map that explains `levels` best: for each deadband and shaping exponent on a grid
/// (0.0005 and 0.002 steps), the three full-scale speeds in closed form (linear least
/// squares), the pair with the smallest squared error (forward and reverse in m/s, the turn
/// in rad/s scaled by the track's half, so both axes weigh as wheel speeds); then
/// `turn_at_max_speed` from the turn at full speed over the same turn standing.
pub fn fit(levels: &[Level], half_track: f64) -> Result<ChairInputMap, ChairCalibrationError> {
    let fwd: Vec<_> = levels.iter().filter(|l| l.u[1] == 0.0 && l.u[0] > 0.0).map(|l| (l.u[0], l.eta[0])).collect();
    let rev: Vec<_> = levels.iter().filter(|l| l.u[1] == 0.0 && l.u[0] < 0.0).map(|l| (-l.u[0], -l.eta[0])).collect();
    let turn: Vec<_> = levels.iter().filter(|l| l.u[0] == 0.0 && l.u[1] > 0.0).map(|l| (l.u[1], l.eta[1] * half_track)).collect();
    if fwd.len() < 3 || rev.len() < 2 || turn.len() < 3 {
        return Err(ChairCalibrationError::Fit("too few levels: forward, reverse and turn levels are needed".into()));
    }
    if [&fwd, &rev, &turn].iter().any(|s| s.iter().any(|(_, v)| !v.is_finite())) {
        return Err(ChairCalibrationError::Fit("a measured speed is not finite".into()));
    }
    let top = |s: &[(f64, f64)]| s.iter().map(|p| p.1).fold(f64::MIN, f64::max);
    if top(&fwd) < 0.05 || top(&rev) < 0.05 || top(&turn) < 0.05 {
        return Err(ChairCalibrationError::Fit(
            "the chair did not move at full deflection (is the power module on, the chair free to move?)".into(),
        ));
    }
    let sse = |db: f64, p: f64| -> (f64, [f64; 3]) {
        let shape = ChairInputMap { deadband: db, shaping_exponent: p, ..Default::default() };
        let mut err = 0.0;
        let mut gains = [0.0; 3];
        for (g, set) in gains.iter_mut().zip([&fwd, &rev, &turn]) {
            // v = g s − c beyond the deadband (c: the speed loops' steady loss to rolling
            // resistance and scrub), clipped at 0: linear least squares in (g, c) on the
            // levels beyond it, the clipped model's error on all.
            let (mut n, mut s1, mut s2, mut sv, mut v1) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for &(u, v) in set.iter() {
                let x = shape.shape(u);
                if x > 0.0 {
                    n += 1.0;
                    s1 += x;
                    s2 += x * x;
                    sv += x * v;
                    v1 += v;
                }
            }
            let det = s2 * n - s1 * s1;
            let (gain, loss) =
                if n >= 2.0 && det > 1e-12 { ((sv * n - s1 * v1) / det, ((sv * s1 - s2 * v1) / det).max(0.0)) } else { (0.0, 0.0) };
            *g = gain;
            err += set.iter().map(|&(u, v)| (v - (gain * shape.shape(u) - loss).max(0.0)).powi(2)).sum::<f64>();
        }
        (err, gains)
    };
    // A coarse grid (deadband 0 to 0.3 by 0.005, exponent 0.5 to 2.5 by 0.02), then a fine one
    // (0.0005, 0.002) about its best.
    let search = |best: (f64, f64, f64, [f64; 3]), dbs: &[f64], ps: &[f64]| {
        let mut best = best;
        for &db in dbs {
            for &p in ps {
                let (e, g) = sse(db, p);
                if e < best.0 {
                    best = (e, db, p, g);
                }
            }
        }
        best
    };
    let grid =
        |from: f64, step: f64, n: i32, lo: f64| -> Vec<f64> { (0..=2 * n).map(|i| (from + (i - n) as f64 * step).max(lo)).collect() };
    let best = search((f64::INFINITY, 0.0, 0.0, [0.0; 3]), &grid(0.15, 0.005, 30, 0.0), &grid(1.5, 0.02, 50, 0.5));
    let best = search(best, &grid(best.1, 0.0005, 10, 0.0), &grid(best.2, 0.002, 10, 0.5));
    let (_, deadband, shaping_exponent, g) = best;
    let mut m = ChairInputMap {
        deadband,
        shaping_exponent,
        max_forward: g[0],
        max_reverse: g[1],
        max_turn: g[2] / half_track,
        turn_at_max_speed: 1.0,
    };
    let standing = levels.iter().find(|l| l.u == [0.0, TURN_AT_SPEED]).map(|l| l.eta[1]);
    let moving = levels.iter().find(|l| l.u == [1.0, TURN_AT_SPEED]).map(|l| (l.eta[0], l.eta[1]));
    if let (Some(w0), Some((v, w))) = (standing, moving) {
        // The chair's turn scale at its measured speed v: 1 − (1 − t)·v/max_forward.
        if w0.abs() > 1e-3 && v > 0.0 {
            let r = (w / w0).clamp(0.0, 1.0);
            m.turn_at_max_speed = (1.0 - (1.0 - r) * m.max_forward / v.min(m.max_forward)).clamp(0.05, 1.0);
        }
    }
    m.validate().map_err(|e| ChairCalibrationError::Fit(format!("the fitted map is not a chair's: {e}")))?;
    Ok(m)
}

/// Identify the input map of `sc`'s simulated chair (its scene's plant, drawn with `seed`, on
/// a free floor):
/// the staircase of [`measure`] on the simulator behind the backend interface, then [`fit`].
/// Nothing of the simulator reaches the result but what the encoders count.
pub fn calibrate_in_sim(sc: &crate::LoadedScenario, seed: u64) -> Result<(ChairInputMap, Vec<Level>), ChairCalibrationError> {
    let ctl = sc.controller()?;
    let mut base = ctl.platform_params();
    base.track /= sc.config.hardware.odometry.track_scale; // the URDF's: `Rig` applies the calibration
    // The same chair on a free floor (the staircase drives about 12 m): the scene's walls and
    // door are not where a calibration is done.
    let mut scene = sc.scene.clone();
    scene.walls.clear();
    scene.door = None;
    let mut backend = crate::SimBackend::new(scene, seed)?;
    let levels = measure(&mut backend, &sc.config, &base)?;
    let half_track = 0.5 * base.track * sc.config.hardware.odometry.track_scale;
    Ok((fit(&levels, half_track)?, levels))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Levels of a chair that follows its map exactly (the oracle: the map's own curve).
    fn ideal(m: &ChairInputMap) -> Vec<Level> {
        let mut out = Vec::new();
        for u in FORWARD {
            out.push(Level { u: [u, 0.0], eta: [m.max_forward * m.shape(u), 0.0] });
        }
        out.push(Level { u: [1.0, TURN_AT_SPEED], eta: [m.max_forward, m.max_turn * m.turn_at_max_speed * m.shape(TURN_AT_SPEED)] });
        for u in REVERSE {
            out.push(Level { u: [u, 0.0], eta: [m.max_reverse * m.shape(u), 0.0] });
        }
        for u in TURN {
            out.push(Level { u: [0.0, u], eta: [0.0, m.max_turn * m.shape(u)] });
        }
        out
    }

    #[test]
    fn the_fit_recovers_an_ideal_chair() {
        let truth = ChairInputMap {
            deadband: 0.1025,
            shaping_exponent: 1.37,
            max_forward: 1.12,
            max_reverse: 0.46,
            max_turn: 1.05,
            turn_at_max_speed: 0.42,
        };
        let m = fit(&ideal(&truth), 0.26).unwrap();
        // The levels bracket the deadband 0.03 apart (0.09, 0.12), and between them a speed
        // loss trades against the deadband: it is found to a sixth of that spacing, the curve
        // beyond it to under 1 %.
        assert!((m.deadband - truth.deadband).abs() < 5e-3, "{m:?}");
        assert!((m.shaping_exponent - truth.shaping_exponent).abs() < 0.01, "{m:?}");
        for (a, b) in [(m.max_forward, truth.max_forward), (m.max_reverse, truth.max_reverse), (m.max_turn, truth.max_turn)] {
            assert!((a / b - 1.0).abs() < 5e-3, "{m:?}");
        }
        assert!((m.turn_at_max_speed - truth.turn_at_max_speed).abs() < 0.01, "{m:?}");
    }

    #[test]
    fn a_chair_that_does_not_move_is_refused() {
        let still: Vec<_> = ideal(&ChairInputMap::default()).into_iter().map(|l| Level { u: l.u, eta: [0.0; 2] }).collect();
        let e = fit(&still, 0.26).unwrap_err().to_string();
        assert!(e.contains("did not move"), "{e}");
        assert!(fit(&still[..2], 0.26).unwrap_err().to_string().contains("too few"));
    }
}
