//! The RGB-D camera's depth stream by ray casting: one ray per pixel through a pinhole
//! model, depth along the optical axis, range limits and range noise growing with the
//! square of the distance (structured-light sensors such as the Xtion).

use crate::convert::{pose, se3};
use crate::rng::SimRng;
use crate::scene::CameraConfig;
use edan_hw::{DepthImage, Intrinsics, Stamp};
use edan_model::Se3;
use rapier3d_f64::glamx::DMat3;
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
    /// This frame's colliders that can be seen, nearest first.
    cands: Vec<Candidate>,
    /// Each tile's candidates.
    tiles: Tiles,
    /// The pixels' rays in the optical frame (fixed by the intrinsics).
    rays: Rays,
}

/// Pixel `(u, v)`'s ray in the optical frame is `(col[u], row[v], 1)`; `norm[v·w + u]` holds
/// its length and inverse.
#[derive(Clone, Debug, Default)]
struct Rays {
    col: Vec<f64>,
    row: Vec<f64>,
    norm: Vec<[f64; 2]>,
    /// The largest norm.
    longest: f64,
}

/// Side of the square tiles the image is culled in, px.
const TILE: u32 = 16;

/// The plane in front of the optical centre the culling clips at, m.
const NEAR_PLANE: f64 = 1e-3;

/// A collider the camera may see this frame.
#[derive(Clone, Copy, Debug)]
struct Candidate {
    handle: ColliderHandle,
    /// Lower bound of the distance of any of its points from the optical centre, m.
    near: f64,
    /// Pixels that can see it: u from, u to, v from, v to (inclusive).
    rect: [u32; 4],
    /// The optical centre in the collider's frame.
    origin: Vector,
    /// Directions from the optical frame to the collider's.
    rot: DMat3,
}

/// Per-tile candidate lists: tile `t`'s are `items[start[t]..start[t + 1]]` (indices into the
/// candidates, nearest first).
#[derive(Clone, Debug, Default)]
struct Tiles {
    start: Vec<u32>,
    items: Vec<u32>,
    fill: Vec<u32>,
}

impl DepthCameraSim {
    /// A camera at `x_k_in_c`.
    pub fn new(cfg: CameraConfig, x_k_in_c: Se3) -> Self {
        let k = Intrinsics::from_fov(cfg.width, cfg.height, cfg.hfov_deg.to_radians(), cfg.vfov_deg.to_radians());
        let n_tiles = (cfg.width.div_ceil(TILE) * cfg.height.div_ceil(TILE)) as usize;
        let tiles =
            Tiles { start: Vec::with_capacity(n_tiles + 1), items: Vec::with_capacity(64 * n_tiles), fill: Vec::with_capacity(n_tiles) };
        let col: Vec<f64> = (0..cfg.width).map(|u| (u as f64 - k.cx) / k.fx).collect();
        let row: Vec<f64> = (0..cfg.height).map(|v| (v as f64 - k.cy) / k.fy).collect();
        let norm = row
            .iter()
            .flat_map(|b| {
                col.iter().map(move |a| {
                    let n = Vector::new(*a, *b, 1.0).length();
                    [n, 1.0 / n]
                })
            })
            .collect::<Vec<_>>();
        let longest = norm.iter().map(|n: &[f64; 2]| n[0]).fold(1.0, f64::max);
        let rays = Rays { col, row, norm, longest };
        DepthCameraSim { cfg, k, x_k_in_c, frames: 0, cands: Vec::with_capacity(256), tiles, rays }
    }

    /// Whether a frame is due at step `step` of `dt` (frames at `rate_hz`, the first at 0).
    pub fn due(&self, step: u64, dt: f64) -> bool {
        let t = step as f64 * dt;
        (t * self.cfg.rate_hz + 1e-9).floor() as u64 >= self.frames
    }

    /// Render into `out` from the chair pose `x_c_in_world`.
    ///
    /// Every pixel's ray is cast against the colliders that can contain its hit only: each
    /// collider's local AABB, clipped at a plane 1 mm before the camera, bounds the pixels its
    /// shape can cover (the extremes of `x/z` and `y/z` over the clipped box) and the distance
    /// of any of its points (the optical centre's distance to the box). The image is cut into
    /// 16×16 tiles, each with its candidates in order of that distance; a pixel stops at the
    /// first candidate farther than its nearest hit. Each cast is parry's `cast_local_ray` on
    /// the collider's shape, the ray turned into the collider's frame by a rotation formed
    /// once per frame: the image is Rapier's query pipeline's to rounding (1 µm, tested), at
    /// a fraction of the cost.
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
        self.cull(world, &p);
        let (tiles, cands, rays) = (&self.tiles, &self.cands, &self.rays);
        let tiles_x = w.div_ceil(TILE) as usize;
        // Rows are rendered on two threads; each row's noise comes from its own generator
        // seeded from this frame's draw, so the image does not depend on the split.
        let frame_seed = rng.next_u64();
        let render_rows = |v0: u32, rows: &mut [f32]| {
            for (i, row) in rows.chunks_mut(w as usize).enumerate() {
                let v = v0 + i as u32;
                let tile_row = (v / TILE) as usize * tiles_x;
                let mut row_rng = SimRng::new(frame_seed ^ (v as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
                let b = rays.row[v as usize];
                let norms = &rays.norm[v as usize * w as usize..(v as usize + 1) * w as usize];
                for (u, px) in row.iter_mut().enumerate() {
                    // The pixel's ray: direction (a, b, 1)/n in the optical frame, n its norm.
                    let [n, inv_n] = norms[u];
                    let d = Vector::new(rays.col[u] * inv_n, b * inv_n, inv_n);
                    let t = tile_row + u / TILE as usize;
                    let mut best = max * n;
                    let mut hit = false;
                    for &ci in &tiles.items[tiles.start[t] as usize..tiles.start[t + 1] as usize] {
                        let c = &cands[ci as usize];
                        if c.near >= best {
                            break;
                        }
                        let Some(co) = world.colliders.get(c.handle) else { continue };
                        let ray = Ray::new(c.origin, c.rot * d);
                        if let Some(toi) = co.shape().cast_local_ray(&ray, best, true) {
                            best = toi;
                            hit = true;
                        }
                    }
                    let mut z = 0.0f32;
                    if hit {
                        let depth = best * inv_n; // along the optical axis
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

    /// This frame's candidates (every enabled collider in front of the camera and within
    /// range, nearest first) and each tile's list of them.
    fn cull(&mut self, world: &PhysicsWorld, x_k: &Pose) {
        let (w, h) = (self.cfg.width, self.cfg.height);
        let k = self.k;
        let inv = x_k.inverse();
        // The longest ray (at the image's corners) reaches max_range along the axis.
        let corner = self.rays.longest;
        let reach = self.cfg.max_range * corner;
        self.cands.clear();
        for (handle, co) in world.colliders.iter() {
            if !co.is_enabled() {
                continue;
            }
            let aabb = co.shape().compute_local_aabb();
            let pose_co = *co.position();
            // The nearest any point of the shape can be: the optical centre's distance to the
            // box in the collider's own frame.
            let o = pose_co.inverse() * x_k.translation;
            let near = (o.clamp(aabb.mins, aabb.maxs) - o).length();
            if !(near <= reach) {
                continue; // out of range (or not a number)
            }
            // The box's corners in the optical frame; its part in front of the plane z = ε
            // is the convex hull of the corners beyond it and of the edges' crossings of it,
            // and its pixels lie within those points' projections.
            let to_k = inv * pose_co;
            let mut c = [Vector::ZERO; 8];
            for (i, ci) in c.iter_mut().enumerate() {
                *ci = to_k
                    * Vector::new(
                        if i & 1 == 0 { aabb.mins.x } else { aabb.maxs.x },
                        if i & 2 == 0 { aabb.mins.y } else { aabb.maxs.y },
                        if i & 4 == 0 { aabb.mins.z } else { aabb.maxs.z },
                    );
            }
            let (mut r0, mut r1) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
            let mut add = |p: Vector| {
                let (a, b) = (p.x / p.z, p.y / p.z);
                r0 = [r0[0].min(a), r0[1].min(b)];
                r1 = [r1[0].max(a), r1[1].max(b)];
            };
            for (i, ci) in c.iter().enumerate() {
                if ci.z >= NEAR_PLANE {
                    add(*ci);
                }
                for bit in [1, 2, 4] {
                    let j = i | bit;
                    if j != i {
                        let (a, b) = (*ci, c[j]);
                        if (a.z < NEAR_PLANE) != (b.z < NEAR_PLANE) {
                            add(a + (b - a) * ((NEAR_PLANE - a.z) / (b.z - a.z)));
                        }
                    }
                }
            }
            // A surface nearer than the plane ε along a ray (the camera inside or touching a
            // shape) can be anywhere in the image.
            let full = near < NEAR_PLANE * corner;
            if full {
                r0 = [f64::NEG_INFINITY; 2];
                r1 = [f64::INFINITY; 2];
            } else if !(r0[0] <= r1[0] && r0[1] <= r1[1]) {
                continue; // wholly behind the camera
            }
            let px = |r: f64, f: f64, c: f64| f * r + c;
            let (u0, u1) = (px(r0[0], k.fx, k.cx), px(r1[0], k.fx, k.cx));
            let (v0, v1) = (px(r0[1], k.fy, k.cy), px(r1[1], k.fy, k.cy));
            if u1 < -1.0 || v1 < -1.0 || u0 > w as f64 || v0 > h as f64 {
                continue; // beside the image
            }
            // Pixels whose centre (integer coordinates) can fall inside, a pixel of margin.
            let (u0, u1) = ((u0.floor() - 1.0).max(0.0), (u1.ceil() + 1.0).min(w as f64 - 1.0));
            let (v0, v1) = ((v0.floor() - 1.0).max(0.0), (v1.ceil() + 1.0).min(h as f64 - 1.0));
            let rot = DMat3::from_quat(to_k.rotation.inverse());
            self.cands.push(Candidate { handle, near, rect: [u0 as u32, u1 as u32, v0 as u32, v1 as u32], origin: o, rot });
        }
        self.sort_and_bin();
    }

    fn sort_and_bin(&mut self) {
        let (w, h) = (self.cfg.width, self.cfg.height);
        let (tx, ty) = (w.div_ceil(TILE) as usize, h.div_ceil(TILE) as usize);
        self.cands.sort_unstable_by(|a, b| a.near.total_cmp(&b.near));
        let t = &mut self.tiles;
        t.start.clear();
        t.start.resize(tx * ty + 1, 0);
        // Counts per tile, then prefix sums, then the items in candidate order.
        for c in &self.cands {
            let [u0, u1, v0, v1] = c.rect;
            for j in (v0 / TILE) as usize..=(v1 / TILE) as usize {
                for i in (u0 / TILE) as usize..=(u1 / TILE) as usize {
                    t.start[j * tx + i + 1] += 1;
                }
            }
        }
        for i in 0..tx * ty {
            t.start[i + 1] += t.start[i];
        }
        t.items.clear();
        t.items.resize(t.start[tx * ty] as usize, 0);
        t.fill.clear();
        t.fill.extend_from_slice(&t.start[..tx * ty]);
        for (ci, c) in self.cands.iter().enumerate() {
            let [u0, u1, v0, v1] = c.rect;
            for j in (v0 / TILE) as usize..=(v1 / TILE) as usize {
                for i in (u0 / TILE) as usize..=(u1 / TILE) as usize {
                    let s = &mut t.fill[j * tx + i];
                    t.items[*s as usize] = ci as u32;
                    *s += 1;
                }
            }
        }
    }
}
