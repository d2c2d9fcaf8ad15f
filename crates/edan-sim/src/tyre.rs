//! Tyre–floor forces: a brush tyre with a deflection state on the planar chair, instead of
//! rigid contacts (with Rapier's contacts the heavy chair on light wheels crept sideways by
//! centimetres per second under the PGS solver, whatever the friction coefficient).
//!
//! Each of the four wheels has a contact point on the floor. Its slip velocity, from the
//! chair's planar velocity, the wheel's spin and (for a caster) its swivel rate, is exactly
//! the residual of the rolling and no-slip constraints of paper Eq. (6):
//! longitudinal `s_l = e·v_Q − r φ̇`, lateral `s_t = n·v_Q`.
//!
//! The tread in the contact patch deflects by `z` (per direction) and relaxes as the tyre
//! rolls on (the relaxation-length model of tyre dynamics, Pacejka, *Tyre and Vehicle
//! Dynamics*, ch. 7): `ż = s − |V| z / σ`, `V` the wheel's rolling speed, `σ` the relaxation
//! length. The force is `F = −k z − c s` (tread stiffness `k`, slip damping `c = μN / v_s`),
//! saturated on the friction circle `μN` (`μN·tanh(|F|/μN)` along `F`); while it slides, the
//! deflection stays at the friction limit (`k|z| ≤ μN`). Rolling at speed `V` the spring
//! gives the slip-angle stiffness `kσ` of a real tyre beside the damping; at standstill it
//! holds a sustained push below `μN` with a deflection of millimetres, where a force from the
//! slip velocity alone let a pushed chair creep at `v_s F / μN` for as long as the push lasted
//! (measured: 6 cm and 0.16 rad in 30 s under 80 N sideways and 18 N·m of yaw).
//!
//! Integration at the control step: the deflection integrates the slip measured at the step's
//! start (so a braked or rubbing wheel counts as it moved) and relaxes implicitly; the spring
//! acts explicitly (√(k/m_eff)·dt ≤ ½ in every contact direction: a stiffer tread is capped
//! there; the scenes' treads are far below, checked by `tests/chair.rs`); the damping of the
//! drive wheels' rolling direction is linearly implicit in the wheel's own spin mode
//! (backward Euler on `s' = −r(τ_m − r F)/J`), so its physical slip stiffness holds at 1 ms;
//! in the other directions it is explicit, with slip scales at least the stability bound
//! `μN·dt / (½ m_eff)` of each direction. Normal loads follow
//! the static weight distribution of the whole robot (arm included) over the four contacts;
//! dynamic load transfer and the chair's pitch and roll are not modelled (the chair moves in
//! the plane).

use crate::world::JointMap;
use edan_model::platform::PlatformParams;

/// Tyre parameters.
#[derive(Clone, Copy, Debug)]
pub struct TyreParams {
    /// Friction coefficient.
    pub mu: f64,
    /// Effective rolling radius of the right and left drive wheel, m.
    pub r_eff: [f64; 2],
    /// Distance between the drive wheels' contacts, m.
    pub track: f64,
    /// Longitudinal slip scale of the drive wheels, m/s (slip stiffness μN/v).
    pub v_long: f64,
    /// Lateral slip scale of the drive wheels, m/s.
    pub v_lat: f64,
    /// Slip scale of the casters, m/s.
    pub v_caster: f64,
    /// Tread stiffness of the drive tyres, rolling and lateral, N/m.
    pub k_drive: [f64; 2],
    /// Tread stiffness of the caster tyres (both directions), N/m.
    pub k_caster: f64,
    /// Relaxation length of every tyre, m.
    pub relaxation: f64,
}

/// Per-step tyre state, for ground truth and tests.
#[derive(Clone, Copy, Debug, Default)]
pub struct TyreState {
    /// Normal loads: right, left drive wheel, right, left caster, N.
    pub normal: [f64; 4],
    /// Longitudinal slip velocity per wheel, m/s.
    pub slip_long: [f64; 4],
    /// Lateral slip velocity per wheel, m/s.
    pub slip_lat: [f64; 4],
    /// Force per wheel in the wheel's (rolling, lateral) directions, N.
    pub force: [[f64; 2]; 4],
    /// Tread deflection per wheel in its (rolling, lateral) directions, m: the state the
    /// next step integrates.
    pub deflection: [[f64; 2]; 4],
}

/// The tyre model.
#[derive(Clone, Debug)]
pub struct Tyres {
    /// Parameters.
    pub p: TyreParams,
    /// Platform geometry (nominal).
    pub geom: PlatformParams,
    /// Effective masses of the contact directions: drive rolling, caster rolling, caster
    /// lateral (from the joint-space inertia about each axis), chair lateral.
    pub m_eff: [f64; 4],
    /// Last state.
    pub state: TyreState,
    /// Friction of each contact relative to `p.mu` (1 nominal; an injected `wheel_slip` lowers it).
    pub mu_scale: [f64; 4],
}

/// The friction circle: `F` scaled to `μN·tanh(|F|/μN)` along itself.
fn saturate(mu_n: f64, f: [f64; 2]) -> [f64; 2] {
    let n = f[0].hypot(f[1]);
    if n < 1e-12 || mu_n <= 0.0 || !n.is_finite() {
        return [0.0, 0.0];
    }
    let k = mu_n * (n / mu_n).tanh() / n;
    [k * f[0], k * f[1]]
}

impl Tyres {
    /// Normal loads by a rigid plate on four equal springs: `N_i = a + b x_i + c y_i`
    /// carrying the weight `w` at the centre of mass `(xc, yc)` (chair frame).
    pub fn normal_loads(&self, w: f64, xc: f64, yc: f64) -> [f64; 4] {
        let g = &self.geom;
        let pts =
            [(0.0, -0.5 * self.p.track), (0.0, 0.5 * self.p.track), (g.casters[0].px, g.casters[0].py), (g.casters[1].px, g.casters[1].py)];
        let mut a = nalgebra::Matrix3::zeros();
        for &(x, y) in &pts {
            let r = nalgebra::Vector3::new(1.0, x, y);
            a += r * r.transpose();
        }
        let rhs = nalgebra::Vector3::new(w, w * xc, w * yc);
        let sol = a.lu().solve(&rhs).unwrap_or_else(|| nalgebra::Vector3::new(w / 4.0, 0.0, 0.0));
        let mut n = [0.0; 4];
        for (k, &(x, y)) in pts.iter().enumerate() {
            n[k] = (sol[0] + sol[1] * x + sol[2] * y).max(0.0);
        }
        n
    }

    /// Compute and apply the tyre forces for this step.
    /// `motor_torque` are the drive torques applied this step (right, left), N·m.
    pub fn apply(&mut self, robot: &mut crate::robot::RobotBodies, map: &JointMap, motor_torque: [f64; 2], dt: f64) {
        let (xi, xid) = robot.root_state();
        let (s, c) = xi[2].sin_cos();
        let vx = c * xid[0] + s * xid[1];
        let vy = -s * xid[0] + c * xid[1];
        let w = xid[2];
        // Weight and centre of mass of the whole robot, in the chair frame.
        let (mut m, mut mc) = (0.0, nalgebra::Vector3::zeros());
        for i in 1..robot.model.joints.len() {
            let inertia = &robot.model.inertias[i];
            m += inertia.mass;
            mc += robot.body_pose(i).act_point(&inertia.com()) * inertia.mass;
        }
        let com = mc / m.max(1e-9);
        let dx = com.x - xi[0];
        let dy = com.y - xi[1];
        let (xc, yc) = (c * dx + s * dy, -s * dx + c * dy);
        let weight = m * edan_model::urdf::STANDARD_GRAVITY;
        let normal = self.normal_loads(weight, xc, yc);
        let g = self.geom;
        let mu0 = self.p.mu;
        let mut st = TyreState { normal, ..Default::default() };
        let world_dir = |bx: f64, by: f64| nalgebra::Vector3::new(c * bx - s * by, s * bx + c * by, 0.0);
        for k in 0..4 {
            let n = normal[k];
            let mu = mu0 * self.mu_scale[k];
            let bound = |n: f64, meff: f64| mu * n * dt / (0.5 * meff);
            let (e, nn, q, spin, radius, body, v_s, v_along);
            if k < 2 {
                let y = if k == 0 { -0.5 * self.p.track } else { 0.5 * self.p.track };
                let phid = robot.joint_state(map.wheels[k]).1;
                e = (1.0, 0.0);
                nn = (0.0, 1.0);
                q = (0.0, y);
                spin = phid;
                radius = self.p.r_eff[k];
                body = map.wheels[k];
                v_s = [self.p.v_long.max(bound(n, self.m_eff[0])), self.p.v_lat.max(bound(n, self.m_eff[3]))];
                let vq = (vx - w * q.1, vy + w * q.0);
                v_along = vq.0 * e.0 + vq.1 * e.1;
                st.slip_long[k] = v_along - radius * spin;
                st.slip_lat[k] = vq.0 * nn.0 + vq.1 * nn.1;
            } else {
                let ck = &g.casters[k - 2];
                let (beta, betad) = robot.joint_state(map.swivels[k - 2]);
                let phid = robot.joint_state(map.caster_wheels[k - 2]).1;
                let (sb, cb) = beta.sin_cos();
                e = (cb, sb);
                nn = (-sb, cb);
                q = (ck.px - ck.trail * cb, ck.py - ck.trail * sb);
                spin = phid;
                radius = ck.radius;
                body = map.caster_wheels[k - 2];
                v_s = [self.p.v_caster.max(bound(n, self.m_eff[1])), self.p.v_caster.max(bound(n, self.m_eff[2]))];
                // Contact velocity: chair motion at Q plus the swivel carrying Q around P.
                let vq = (vx - w * q.1 + ck.trail * betad * sb, vy + w * q.0 - ck.trail * betad * cb);
                v_along = vq.0 * e.0 + vq.1 * e.1;
                st.slip_long[k] = v_along - radius * spin;
                st.slip_lat[k] = vq.0 * nn.0 + vq.1 * nn.1;
            }
            // The tread's deflection integrates the slip the last step produced (measured, so that
            // a braked or rubbing wheel counts as it moved) and relaxes with the rolling speed.
            // Each stiffness at most the explicit spring's safe bound ω·dt ≤ ½ in its direction
            // (the scene's values are far below it; a stiffer tread cannot go unstable).
            let mass = if k < 2 { [self.m_eff[0], self.m_eff[3]] } else { [self.m_eff[1], self.m_eff[2]] };
            let k_max = |m: f64| 0.25 * m / (dt * dt);
            let kk = if k < 2 { self.p.k_drive } else { [self.p.k_caster; 2] };
            let kk = [kk[0].min(k_max(mass[0])), kk[1].min(k_max(mass[1]))];
            // Rolling speed: the wheel centre's or the tread's, whichever is faster.
            let v_roll = v_along.abs().max((radius * spin).abs());
            let rho = 1.0 / (1.0 + dt * v_roll / self.p.relaxation.max(1e-6));
            let s_now = [st.slip_long[k], st.slip_lat[k]];
            let z0 = self.state.deflection[k];
            let mut z = [rho * (z0[0] + dt * s_now[0]), rho * (z0[1] + dt * s_now[1])];
            let mut f = [0.0; 2];
            if n > 0.0 {
                // Spring explicit (see the module's notes), damping as described there.
                f[1] = -kk[1] * z[1] - mu * n * s_now[1] / v_s[1];
                if k < 2 {
                    // Linearly implicit in the wheel's spin mode: backward Euler on the damping
                    // (a braked wheel's spin does not answer the force: explicit then).
                    let j = self.m_eff[0] * radius * radius;
                    let cs = mu * n / self.p.v_long;
                    let free = robot.dynamics.brake[map.wheels[k] - 1] == 0.0;
                    let a = if free { dt * radius * radius / j } else { 0.0 };
                    let s_pred = if free { s_now[0] - dt * radius * motor_torque[k] / j } else { s_now[0] };
                    f[0] = (-kk[0] * z[0] - cs * s_pred) / (1.0 + cs * a);
                } else {
                    f[0] = -kk[0] * z[0] - mu * n * s_now[0] / v_s[0];
                }
                f = saturate(mu * n, f);
                // Sliding: the tread's deflection stays at the friction limit.
                let held = (kk[0] * z[0]).hypot(kk[1] * z[1]);
                if held > mu * n {
                    let r = mu * n / held;
                    z = [z[0] * r, z[1] * r];
                }
            }
            st.deflection[k] = z;
            st.force[k] = f;
            let fw = world_dir(e.0, e.1) * f[0] + world_dir(nn.0, nn.1) * f[1];
            // Drive wheels roll on their effective radius: the contact is that far below the axle.
            let zc = if k < 2 { g.wheel_radius - self.p.r_eff[k] } else { 0.0 };
            let point = nalgebra::Vector3::new(xi[0] + c * q.0 - s * q.1, xi[1] + s * q.0 + c * q.1, zc);
            robot.apply_point_force(body, &point, &fw);
        }
        self.state = st;
    }
}
