//! The mobile platform of type (2,0), paper Eq. (4) and Eq. (6), and wheel odometry.
//!
//! Frame C sits at the midpoint of the drive axle on the floor, x forward, y left, z up.
//! The configuration is `q_b = (ξ, β, φ) = (x, y, θ, β3, β4, φ1, φ2, φ3, φ4)`:
//! `ξ` the pose of C in the floor frame F, `β3, β4` the swivel angles of the right and left
//! casters (0 when the wheel trails straight behind its swivel axis, i.e. rolls forward),
//! `φ1, φ2` the right and left drive wheels, `φ3, φ4` the caster wheels. The body velocity
//! of C is `ν = (v_x, v_y, ω) = Σ η` with `η = (v, ω)` (forward and angular velocity).
//!
//! Sign conventions, derived here from the geometry: a caster's contact point is
//! `Q = P − d (cos β, sin β)` for swivel axis `P = (p_x, p_y)` and trail `d`. Its lateral
//! no-slip condition gives the rows of `B(β)`, its rolling condition (wheel radius `r_c`)
//! the caster rows of `E(β)`:
//! ```text
//! β̇ = [−sin β, cos β, p_x cos β + p_y sin β − d] ν / d
//! φ̇_c = [cos β, sin β, p_x sin β − p_y cos β] ν / r_c
//! ```
//! and the fixed wheels at `(0, ∓l/2)` roll at `φ̇1,2 = (v_x ± ω l/2)/r`, which inverts to the
//! `η` of Eq. (6).

use crate::error::{ModelError, Result};
use crate::model::Model;
use nalgebra::{Matrix2, SMatrix, Vector2};

/// Geometry of one off-centred caster.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Caster {
    /// Swivel axis position in C, m.
    pub px: f64,
    /// Swivel axis position in C, m.
    pub py: f64,
    /// Trail: horizontal distance from the swivel axis to the wheel's contact point, m
    /// (typical 0.03–0.08).
    pub trail: f64,
    /// Caster wheel radius, m (typical 0.075–0.125).
    pub radius: f64,
}

/// Parameters of the (2,0) platform.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlatformParams {
    /// Drive wheel radius `r`, m (EDAN: 0.175).
    pub wheel_radius: f64,
    /// Distance `l` between the drive wheel centres, m (EDAN: 0.52).
    pub track: f64,
    /// Casters 3 (right) and 4 (left).
    pub casters: [Caster; 2],
}

/// The 9×2 matrix `s(q_b)` of Eq. (6).
pub type PlatformS = SMatrix<f64, 9, 2>;

impl PlatformParams {
    /// Read `r`, `l` and the caster geometry off a model of EDAN's URDF: wheel radius is
    /// the drive axle height above C (C is on the floor), track the lateral distance of the
    /// wheel joints; caster swivel positions, trail and radius from the caster joints.
    pub fn from_model(model: &Model) -> Result<PlatformParams> {
        use crate::edan::{CASTER_3, CASTER_4, WHEEL_1, WHEEL_2};
        // Joint frames exist both for movable and for locked joints; their placement in the
        // chair frame is the same at q = 0 either way.
        let chair = model.frame_id(crate::edan::FRAME_CHAIR)?;
        let mut data = crate::Data::new(model);
        let q = vec![0.0; model.nv()];
        crate::forward_kinematics(model, &mut data, &q);
        crate::update_frame_placements(model, &mut data);
        let x_c = data.o_mf[chair].inverse();
        let pos = |name: &str| -> Result<nalgebra::Vector3<f64>> {
            let f = model.frame_id(name)?;
            Ok(x_c.mul(&data.o_mf[f]).trans)
        };
        let (w1, w2) = (pos(WHEEL_1)?, pos(WHEEL_2)?);
        let caster = |(swivel, wheel): (&str, &str)| -> Result<Caster> {
            let (s, w) = (pos(swivel)?, pos(wheel)?);
            Ok(Caster { px: s.x, py: s.y, trail: ((s.x - w.x).powi(2) + (s.y - w.y).powi(2)).sqrt(), radius: w.z })
        };
        let p = PlatformParams {
            wheel_radius: 0.5 * (w1.z + w2.z),
            track: (w2.y - w1.y).abs(),
            casters: [caster(CASTER_3)?, caster(CASTER_4)?],
        };
        p.validate()?;
        Ok(p)
    }

    /// Check that every length is finite and positive.
    pub fn validate(&self) -> Result<()> {
        let check = |name: &str, x: f64| {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err(ModelError::Parameter { name: name.into(), what: format!("{x} m, expected a finite positive length") })
            }
        };
        check("wheel_radius", self.wheel_radius)?;
        check("track", self.track)?;
        for (k, c) in self.casters.iter().enumerate() {
            check(&format!("casters[{k}].trail"), c.trail)?;
            check(&format!("casters[{k}].radius"), c.radius)?;
            if !c.px.is_finite() || !c.py.is_finite() {
                return Err(ModelError::Parameter { name: format!("casters[{k}].px/py"), what: "not finite".into() });
            }
        }
        Ok(())
    }

    /// `η = [[r/2, r/2], [r/l, −r/l]] (φ̇1, φ̇2)`, paper Eq. (6).
    #[inline]
    pub fn eta_from_wheel_rates(&self, dphi1: f64, dphi2: f64) -> Vector2<f64> {
        let (r, l) = (self.wheel_radius, self.track);
        Vector2::new(0.5 * r * (dphi1 + dphi2), r / l * (dphi1 - dphi2)) // Eq. (6)
    }

    /// The inverse of [`Self::eta_from_wheel_rates`].
    #[inline]
    pub fn wheel_rates_from_eta(&self, eta: &Vector2<f64>) -> Vector2<f64> {
        let (r, l) = (self.wheel_radius, self.track);
        Vector2::new((eta[0] + 0.5 * l * eta[1]) / r, (eta[0] - 0.5 * l * eta[1]) / r)
    }

    /// The 2×2 matrix of Eq. (6) mapping wheel rates to `η`.
    pub fn wheel_matrix(&self) -> Matrix2<f64> {
        let (r, l) = (self.wheel_radius, self.track);
        Matrix2::new(r / 2.0, r / 2.0, r / l, -r / l)
    }
}

/// `Σ`: the constant 3×2 null space of the fixed wheels' constraints, `ν = Σ η`.
pub fn sigma() -> SMatrix<f64, 3, 2> {
    SMatrix::<f64, 3, 2>::new(1.0, 0.0, 0.0, 0.0, 0.0, 1.0)
}

/// `B(β)` (2×3) and `E(β)` (4×3): swivel rates `β̇ = B ν` and wheel rates `φ̇ = E ν` for a
/// body velocity `ν = (v_x, v_y, ω)` of C.
pub fn caster_matrices(p: &PlatformParams, beta: [f64; 2]) -> (SMatrix<f64, 2, 3>, SMatrix<f64, 4, 3>) {
    let mut b = SMatrix::<f64, 2, 3>::zeros();
    let mut e = SMatrix::<f64, 4, 3>::zeros();
    let (r, l) = (p.wheel_radius, p.track);
    e[(0, 0)] = 1.0 / r;
    e[(0, 2)] = 0.5 * l / r;
    e[(1, 0)] = 1.0 / r;
    e[(1, 2)] = -0.5 * l / r;
    for k in 0..2 {
        let c = &p.casters[k];
        let (s, co) = beta[k].sin_cos();
        b[(k, 0)] = -s / c.trail;
        b[(k, 1)] = co / c.trail;
        b[(k, 2)] = (c.px * co + c.py * s - c.trail) / c.trail;
        e[(2 + k, 0)] = co / c.radius;
        e[(2 + k, 1)] = s / c.radius;
        e[(2 + k, 2)] = (c.px * s - c.py * co) / c.radius;
    }
    (b, e)
}

/// `s(q_b)` of Eq. (6): `q̇_b = s(q_b) η`, with `q_b = (x, y, θ, β3, β4, φ1..φ4)`.
pub fn platform_s(p: &PlatformParams, qb: &[f64; 9]) -> PlatformS {
    let (st, ct) = qb[2].sin_cos();
    let (b, e) = caster_matrices(p, [qb[3], qb[4]]);
    let sg = sigma();
    let mut s = PlatformS::zeros();
    // R(θ)ᵀ Σ: forward velocity along the heading, ω about z.
    s[(0, 0)] = ct;
    s[(1, 0)] = st;
    s[(2, 1)] = 1.0;
    s.fixed_view_mut::<2, 2>(3, 0).copy_from(&(b * sg)); // B(β) Σ, Eq. (6)
    s.fixed_view_mut::<4, 2>(5, 0).copy_from(&(e * sg)); // E(β) Σ, Eq. (6)
    s
}

/// `ṡ = d/dt s(q_b)` along `q̇_b = s(q_b) η`.
pub fn platform_s_dot(p: &PlatformParams, qb: &[f64; 9], eta: &Vector2<f64>) -> PlatformS {
    let s = platform_s(p, qb);
    let qbdot = s * eta;
    let (st, ct) = qb[2].sin_cos();
    let mut sd = PlatformS::zeros();
    sd[(0, 0)] = -st * qbdot[2];
    sd[(1, 0)] = ct * qbdot[2];
    for k in 0..2 {
        let c = &p.casters[k];
        let (sb, cb) = qb[3 + k].sin_cos();
        let bd = qbdot[3 + k];
        // ∂/∂β of the B row times Σ, then of the E row times Σ.
        sd[(3 + k, 0)] = -cb / c.trail * bd;
        sd[(3 + k, 1)] = (-c.px * sb + c.py * cb) / c.trail * bd;
        sd[(7 + k, 0)] = -sb / c.radius * bd;
        sd[(7 + k, 1)] = (c.px * cb + c.py * sb) / c.radius * bd;
    }
    sd
}

/// Platform state estimated from the wheel encoders.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Odometry {
    /// Platform parameters.
    pub params: PlatformParams,
    /// `q_b = (x, y, θ, β3, β4, φ1, φ2, φ3, φ4)`.
    pub qb: [f64; 9],
    /// Last estimated `η = (v, ω)` (m/s, rad/s).
    pub eta: Vector2<f64>,
    initialized: bool,
}

impl Odometry {
    /// Start at `ξ = (x, y, θ)` with casters at `beta` (their true angles are not measured;
    /// they converge to the direction of travel as the chair moves).
    pub fn new(params: PlatformParams, xi: [f64; 3], beta: [f64; 2]) -> Odometry {
        Odometry { params, qb: [xi[0], xi[1], xi[2], beta[0], beta[1], 0.0, 0.0, 0.0, 0.0], eta: Vector2::zeros(), initialized: false }
    }

    /// Reset the pose (as a task does at its start), keeping the caster estimate.
    pub fn reset_pose(&mut self, xi: [f64; 3]) {
        self.qb[0] = xi[0];
        self.qb[1] = xi[1];
        self.qb[2] = xi[2];
    }

    /// Take the absolute wheel angles `φ1, φ2` (rad) measured `dt` seconds after the last
    /// ones. The first call only latches them. Assuming constant `η` over the tick, the pose
    /// is integrated exactly (an arc of a circle, not a forward-Euler step); the casters,
    /// whose equations are linear in `η` and hence depend on the path only, with RK4 in
    /// path-normalized time, sub-stepped for large increments.
    pub fn update(&mut self, phi1: f64, phi2: f64, dt: f64) {
        if !self.initialized || !phi1.is_finite() || !phi2.is_finite() {
            if phi1.is_finite() && phi2.is_finite() {
                self.qb[5] = phi1;
                self.qb[6] = phi2;
                self.initialized = true;
            }
            return;
        }
        let (d1, d2) = (phi1 - self.qb[5], phi2 - self.qb[6]);
        self.qb[5] = phi1;
        self.qb[6] = phi2;
        let inc = self.params.eta_from_wheel_rates(d1, d2); // (Δs, Δθ) over the tick, Eq. (6)
        self.integrate(inc[0], inc[1]);
        if dt > 0.0 {
            self.eta = inc / dt;
        }
    }

    /// Move along an arc of length `ds` turning by `dth` (exact for constant `η`), and the
    /// casters with it.
    pub fn integrate(&mut self, ds: f64, dth: f64) {
        let th = self.qb[2];
        let half = 0.5 * dth;
        // sin(x)/x, with its series near 0.
        let sinc = if half.abs() < 1e-4 { 1.0 - half * half / 6.0 } else { half.sin() / half };
        let chord = ds * sinc;
        self.qb[0] += chord * (th + half).cos();
        self.qb[1] += chord * (th + half).sin();
        self.qb[2] = th + dth;
        // Casters: dβ/dτ = B(β) Σ (Δs, Δθ), dφ_c/dτ = E(β) Σ (Δs, Δθ), τ ∈ [0, 1].
        let min_trail = self.params.casters[0].trail.min(self.params.casters[1].trail);
        let scale = (ds.abs() + dth.abs() * 1.0) / min_trail;
        let steps = ((scale / 0.05).ceil() as usize).clamp(1, 10_000);
        let h = 1.0 / steps as f64;
        let inc = Vector2::new(ds, dth);
        let f = |beta: [f64; 2]| -> [f64; 4] {
            let (b, e) = caster_matrices(&self.params, beta);
            let sg = sigma();
            let bd = b * sg * inc;
            let ed = e * sg * inc;
            [bd[0], bd[1], ed[2], ed[3]]
        };
        let mut y = [self.qb[3], self.qb[4], self.qb[7], self.qb[8]];
        for _ in 0..steps {
            let k1 = f([y[0], y[1]]);
            let k2 = f([y[0] + 0.5 * h * k1[0], y[1] + 0.5 * h * k1[1]]);
            let k3 = f([y[0] + 0.5 * h * k2[0], y[1] + 0.5 * h * k2[1]]);
            let k4 = f([y[0] + h * k3[0], y[1] + h * k3[1]]);
            for i in 0..4 {
                y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
            }
        }
        self.qb[3] = y[0];
        self.qb[4] = y[1];
        self.qb[7] = y[2];
        self.qb[8] = y[3];
    }

    /// Pose `ξ = (x, y, θ)`.
    pub fn xi(&self) -> [f64; 3] {
        [self.qb[0], self.qb[1], self.qb[2]]
    }
}
