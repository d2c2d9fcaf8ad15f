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
        let (min, noise) = (self.cfg.min_range, self.cfg.noise_at_1m);
        let k = self.k;
        // Rows are rendered on two threads; each row's noise comes from its own generator
        // seeded from this frame's draw, so the image does not depend on the split.
        let frame_seed = rng.next_u64();
        let render_rows = |v0: u32, rows: &mut [f32]| {
            // A query pipeline per thread (it is a view of the broad phase, cheap to make).
            let qp = world.broad_phase.as_query_pipeline(
                world.narrow_phase.query_dispatcher(),
                &world.bodies,
                &world.colliders,
                QueryFilter::default(),
            );
            for (i, row) in rows.chunks_mut(w as usize).enumerate() {
                let v = v0 + i as u32;
                let mut row_rng = SimRng::new(frame_seed ^ (v as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
                for (u, px) in row.iter_mut().enumerate() {
                    let d_k = Vector::new((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0);
                    let n = d_k.length();
                    let dir = p.rotation * (d_k / n);
                    let ray = Ray::new(p.translation, dir);
                    let mut z = 0.0f32;
                    if let Some((_, toi)) = qp.cast_ray(&ray, max * n, true) {
                        let depth = toi / n; // along the optical axis
                        if depth >= min && depth <= max {
                            let noisy = depth + noise * depth * depth * row_rng.gaussian();
                            z = noisy.max(0.0) as f32;
                        }
                    }
                    *px = z;
                }
            }
        };
        let (top, bottom) = out.depth_m[..(w * h) as usize].split_at_mut(((h / 2) * w) as usize);
        std::thread::scope(|sc| {
            sc.spawn(|| render_rows(0, top));
            render_rows(h / 2, bottom);
        });
        self.frames += 1;
    }
}
