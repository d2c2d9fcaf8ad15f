//! The RGB-D camera's depth stream by ray casting: one ray per pixel through a pinhole
//! model, depth along the optical axis, range limits and range noise growing with the
//! square of the distance (structured-light sensors such as the Xtion).

use crate::convert::{pose, se3};
use crate::rng::SimRng;
use crate::scene::CameraConfig;
use edan_hw::{DepthImage, Intrinsics, Stamp};
use edan_model::Se3;
use rapier3d_f64::prelude::*;

/// The simulated depth camera.
#[derive(Clone, Debug)]
pub struct DepthCameraSim {
    /// Parameters.
    pub cfg: CameraConfig,
    /// Intrinsics.
    pub k: Intrinsics,
    /// Pose of the optical frame K in the chair frame C.
    pub x_k_in_c: Se3,
    /// Frames rendered.
    pub frames: u64,
}

impl DepthCameraSim {
    /// A camera at `x_k_in_c`.
    pub fn new(cfg: CameraConfig, x_k_in_c: Se3) -> Self {
        let k = Intrinsics::from_fov(cfg.width, cfg.height, cfg.hfov_deg.to_radians(), cfg.vfov_deg.to_radians());
        DepthCameraSim { cfg, k, x_k_in_c, frames: 0 }
    }

    /// Whether a frame is due at step `step` of `dt` (frames at `rate_hz`, the first at 0).
    pub fn due(&self, step: u64, dt: f64) -> bool {
        let t = step as f64 * dt;
        (t * self.cfg.rate_hz + 1e-9).floor() as u64 >= self.frames
    }

    /// Render into `out` from the chair pose `x_c_in_world`.
    pub fn render(&mut self, world: &PhysicsWorld, x_c_in_world: &Se3, rng: &mut SimRng, stamp: Stamp, out: &mut DepthImage) {
        let x = x_c_in_world.mul(&self.x_k_in_c);
        let p = pose(&x);
        let qp = world.broad_phase.as_query_pipeline(
            world.narrow_phase.query_dispatcher(),
            &world.bodies,
            &world.colliders,
            QueryFilter::default(),
        );
        let (w, h) = (self.cfg.width, self.cfg.height);
        out.stamp = stamp;
        out.width = w;
        out.height = h;
        out.intrinsics = self.k;
        let xc = se3(&pose(&self.x_k_in_c));
        for c in 0..4 {
            for r in 0..4 {
                out.x_camera_in_chair[c * 4 + r] = if r < 3 && c < 3 {
                    xc.rot[(r, c)]
                } else if r < 3 {
                    xc.trans[r]
                } else if c == 3 {
                    1.0
                } else {
                    0.0
                };
            }
        }
        let max = self.cfg.max_range;
        for v in 0..h {
            for u in 0..w {
                let d_k = Vector::new((u as f64 - self.k.cx) / self.k.fx, (v as f64 - self.k.cy) / self.k.fy, 1.0);
                let n = d_k.length();
                let dir = p.rotation * (d_k / n);
                let ray = Ray::new(p.translation, dir);
                let mut z = 0.0f32;
                if let Some((_, toi)) = qp.cast_ray(&ray, max * n, true) {
                    let depth = toi / n; // along the optical axis
                    if depth >= self.cfg.min_range && depth <= max {
                        let noisy = depth + self.cfg.noise_at_1m * depth * depth * rng.gaussian();
                        z = noisy.max(0.0) as f32;
                    }
                }
                out.depth_m[(v * w + u) as usize] = z;
            }
        }
        self.frames += 1;
    }
}
