//! Door perception on a depth image (paper Sec. IV-C.1, Fig. 6): the door plane by a robust
//! fit (RANSAC over vertical planes, refined by least squares on its inliers), the handle as
//! the largest compact blob standing out of that plane toward the camera, the leaf's own plane
//! beside the handle on the hinge side when that side is known (a leaf is rarely flush with
//! its wall), and the handle's grip point and the door frame from them.
//!
//! The paper finds the handle in the RGB image with a RetinaNet box detector trained on real
//! images and intersects its ray with the door plane; here the handle is found geometrically
//! in depth (the simulated camera has no RGB), which needs the lever to stand out of the door
//! by a few centimetres (real levers stand 5-7 cm off the leaf).
//!
//! Runs beside the control loop, not in its tick: it allocates its point buffers.

use edan_model::Se3;
use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// Parameters of the detector.
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct PerceptionConfig {
    /// Pixels are sampled every `stride` for the plane fit (1 = all).
    pub stride: u32,
    /// RANSAC hypotheses.
    pub ransac_iterations: u32,
    /// Inlier distance to the plane, m.
    pub inlier_tolerance: f64,
    /// Largest tilt of the door's normal out of the floor plane accepted, rad.
    pub max_tilt: f64,
    /// Points used lie between these heights above the floor, m (excludes floor and ceiling).
    pub height_range: [f64; 2],
    /// A handle pixel stands this far in front of the plane, m (from, to).
    pub handle_offset: [f64; 2],
    /// The handle blob's extent along the door, m (from, to).
    pub handle_length: [f64; 2],
    /// Fewest pixels in the handle blob.
    pub handle_min_pixels: u32,
    /// Seed of the RANSAC sampler (the result is a function of the image and this seed).
    pub seed: u64,
    /// The leaf's plane is fitted on this much of the door beyond the lever's tip, toward
    /// the hinge, m (see [`Self::hinge_side`]).
    pub leaf_window: f64,
    /// The hinge side of the door looked for, when known (the running task's door model sets
    /// it for each image). Known, the door's plane is the leaf's own, fitted beside the lever
    /// on the hinge side: the plane through wall and leaf together tilts by their step (a
    /// leaf a centimetre behind the wall's face tilts it by about 12 mrad from 1.15 m, where
    /// the view is uneven). Unknown, it is the plane of wall and leaf together.
    #[serde(skip)]
    pub hinge_side: Option<HingeSide>,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        PerceptionConfig {
            stride: 2,
            ransac_iterations: 300,
            inlier_tolerance: 0.02,
            max_tilt: 0.15,
            height_range: [0.3, 1.9],
            handle_offset: [0.03, 0.15],
            handle_length: [0.06, 0.25],
            handle_min_pixels: 20,
            seed: 1,
            leaf_window: 0.4,
            hinge_side: None,
        }
    }
}

/// Why no door was found.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum PerceptionError {
    /// The image is malformed.
    #[error("depth image: {0}")]
    BadImage(String),
    /// Too few valid points for a plane.
    #[error("no door plane: only {0} valid points in the height band")]
    TooFewPoints(usize),
    /// No vertical plane with enough support.
    #[error("no vertical door plane found ({0} inliers at best)")]
    NoPlane(usize),
    /// No handle-sized blob in front of the plane.
    #[error("door plane found, but no handle stands out of it ({0} candidate pixels)")]
    NoHandle(usize),
}

/// What the detector found, in the chair frame C at the image's time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DoorDetection {
    /// Unit normal of the door plane, horizontal, pointing toward the camera: the leaf's
    /// own plane when the hinge side was known ([`PerceptionConfig::hinge_side`]), else the
    /// plane of the door and its wall together.
    pub normal: Vector3<f64>,
    /// A point of the plane (the inliers' centroid), m.
    pub plane_point: Vector3<f64>,
    /// RMS distance of the inliers to the plane, m.
    pub plane_rms: f64,
    /// Inliers of the plane.
    pub plane_inliers: usize,
    /// Angular standard error of the normal, rad.
    pub normal_sigma: f64,
    /// Centre of the handle blob, m.
    pub handle_centroid: Vector3<f64>,
    /// The blob's two ends along the door's horizontal direction `up × normal`: the
    /// smallest and largest coordinate, as points, m.
    pub handle_ends: [Vector3<f64>; 2],
    /// Pixels in the handle blob.
    pub handle_pixels: usize,
    /// Standard error of the handle centroid, m.
    pub handle_sigma: f64,
}

/// Which side of the door its hinge is on, seen from the approach side.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum HingeSide {
    /// Hinge on the right.
    Right,
    /// Hinge on the left.
    Left,
}

/// What is known about the door beyond what the camera sees (the paper: "the orientation of
/// the handle is already known w.r.t. the door").
#[derive(Clone, Copy, Debug, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct DoorModel {
    /// Hinge side seen from the approach side.
    pub hinge_side: HingeSide,
    /// Distance along the leaf from the hinge axis to the grip point, m.
    pub grip_from_hinge: f64,
    /// Distance of the lever's axis in front of the leaf's centre plane, m.
    pub grip_standoff: f64,
    /// Where the hand grips the lever, as a fraction of the lever's length from its pivot.
    pub grip_fraction: f64,
    /// Radius of the lever's cross-section (its seen face lies this far in front of its axis), m.
    pub lever_radius: f64,
}

/// The door as the task uses it, in the frame the detection was transformed into.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DoorFrames {
    /// The door frame D: origin on the hinge axis at floor height, x̂ along the closed leaf
    /// from the hinge toward the free edge, ŷ the push direction (away from the camera),
    /// ẑ = x̂ × ŷ; opening the door is a positive rotation about ẑ.
    pub door: Se3,
    /// The grip point on the lever, m.
    pub grip: Vector3<f64>,
    /// The lever's pivot, m.
    pub pivot: Vector3<f64>,
}

/// A small deterministic generator (SplitMix64) for the RANSAC samples.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n as u64) as usize
    }
}

/// Intrinsics of a pinhole camera, px.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pinhole {
    /// Focal length x.
    pub fx: f64,
    /// Focal length y.
    pub fy: f64,
    /// Principal point x.
    pub cx: f64,
    /// Principal point y.
    pub cy: f64,
}

/// Detect the door and its handle in a depth image (`depth[v·width + u]`, metres along the
/// optical axis, 0 = no return) seen by a camera with intrinsics `k` at pose `x_c_k` (the
/// optical frame K in the chair frame C).
pub fn detect_door(
    depth: &[f32],
    width: u32,
    height: u32,
    k: &Pinhole,
    x_c_k: &Se3,
    cfg: &PerceptionConfig,
) -> Result<DoorDetection, PerceptionError> {
    let (w, h) = (width as usize, height as usize);
    if w == 0 || h == 0 || depth.len() < w * h {
        return Err(PerceptionError::BadImage(format!("{width}×{height} needs {} values, has {}", w * h, depth.len())));
    }
    if ![k.fx, k.fy, k.cx, k.cy].iter().all(|x| x.is_finite()) || k.fx <= 0.0 || k.fy <= 0.0 {
        return Err(PerceptionError::BadImage(format!("intrinsics {k:?} are not a camera")));
    }
    let point = |u: usize, v: usize| -> Option<Vector3<f64>> {
        let d = depth[v * w + u] as f64;
        if !(d > 0.0 && d.is_finite()) {
            return None;
        }
        let p_k = Vector3::new((u as f64 - k.cx) / k.fx * d, (v as f64 - k.cy) / k.fy * d, d);
        Some(x_c_k.act_point(&p_k))
    };
    let in_band = |p: &Vector3<f64>| p.z >= cfg.height_range[0] && p.z <= cfg.height_range[1];
    let stride = cfg.stride.max(1) as usize;
    let mut pts = Vec::with_capacity(w * h / (stride * stride) + 1);
    for v in (0..h).step_by(stride) {
        for u in (0..w).step_by(stride) {
            if let Some(p) = point(u, v).filter(in_band) {
                pts.push(p);
            }
        }
    }
    if pts.len() < 50 {
        return Err(PerceptionError::TooFewPoints(pts.len()));
    }
    // RANSAC over vertical planes.
    let mut rng = Rng(cfg.seed);
    let tol = cfg.inlier_tolerance;
    let (mut best_n, mut best_p, mut best_count) = (Vector3::zeros(), Vector3::zeros(), 0usize);
    for _ in 0..cfg.ransac_iterations {
        let (a, b, c) = (pts[rng.below(pts.len())], pts[rng.below(pts.len())], pts[rng.below(pts.len())]);
        let n = (b - a).cross(&(c - a));
        let nn = n.norm();
        if nn < 1e-6 {
            continue;
        }
        let n = n / nn;
        if n.z.abs() > cfg.max_tilt.sin() {
            continue;
        }
        let count = pts.iter().filter(|p| (*p - a).dot(&n).abs() < tol).count();
        if count > best_count {
            (best_n, best_p, best_count) = (n, a, count);
        }
    }
    if best_count < 50 {
        return Err(PerceptionError::NoPlane(best_count));
    }
    // Least squares on the inliers.
    let inliers: Vec<Vector3<f64>> = pts.iter().copied().filter(|p| (p - best_p).dot(&best_n).abs() < tol).collect();
    let wall = PlaneFit::of(&inliers, &x_c_k.trans).ok_or(PerceptionError::NoPlane(best_count))?;
    let (n, centroid) = (wall.normal, wall.centroid);
    // Handle: full-resolution pixels standing out of the plane, grouped into 4-connected
    // blobs; the largest blob of a handle's size wins.
    let mut cand = vec![false; w * h];
    let mut n_cand = 0usize;
    for v in 0..h {
        for u in 0..w {
            if let Some(p) = point(u, v) {
                let off = (p - centroid).dot(&n);
                if off >= cfg.handle_offset[0] && off <= cfg.handle_offset[1] && in_band(&p) {
                    cand[v * w + u] = true;
                    n_cand += 1;
                }
            }
        }
    }
    let along = Vector3::z().cross(&n); // horizontal direction in the door plane
    let mut seen = vec![false; w * h];
    let mut stack = Vec::new();
    let mut best: Option<(usize, Vec<Vector3<f64>>)> = None;
    for start in 0..w * h {
        if !cand[start] || seen[start] {
            continue;
        }
        let mut blob = Vec::new();
        seen[start] = true;
        stack.push(start);
        while let Some(i) = stack.pop() {
            let (u, v) = (i % w, i / w);
            if let Some(p) = point(u, v) {
                blob.push(p);
            }
            let mut visit = |j: usize| {
                if cand[j] && !seen[j] {
                    seen[j] = true;
                    stack.push(j);
                }
            };
            if u > 0 {
                visit(i - 1);
            }
            if u + 1 < w {
                visit(i + 1);
            }
            if v > 0 {
                visit(i - w);
            }
            if v + 1 < h {
                visit(i + w);
            }
        }
        if blob.len() < cfg.handle_min_pixels as usize {
            continue;
        }
        let (lo, hi) = blob.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.dot(&along)), hi.max(p.dot(&along))));
        let len = hi - lo;
        let z = blob.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.z), hi.max(p.z)));
        if len < cfg.handle_length[0] || len > cfg.handle_length[1] || z.1 - z.0 > 0.5 * cfg.handle_length[1] {
            continue;
        }
        if best.as_ref().is_none_or(|(b, _)| blob.len() > *b) {
            best = Some((blob.len(), blob));
        }
    }
    let Some((count, blob)) = best else {
        return Err(PerceptionError::NoHandle(n_cand));
    };
    let c = blob.iter().sum::<Vector3<f64>>() / count as f64;
    let var = blob.iter().map(|p| (p - c).norm_squared()).sum::<f64>() / count as f64;
    let (lo, hi) = blob.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.dot(&along)), hi.max(p.dot(&along))));
    let end = |s: f64| c + along * (s - c.dot(&along));
    // The leaf's own plane: the door's plane points beyond the lever's tip toward the hinge
    // (the lever points from its pivot at the free edge toward the hinge), starting 2 cm past
    // the tip. `along` = ẑ × n runs toward the right seen from the camera: a hinge on the
    // right lies beyond the larger end.
    let leaf = cfg.hinge_side.and_then(|side| {
        let (from, to) = match side {
            HingeSide::Right => (hi + 0.02, hi + 0.02 + cfg.leaf_window),
            HingeSide::Left => (lo - 0.02 - cfg.leaf_window, lo - 0.02),
        };
        let on_leaf: Vec<Vector3<f64>> =
            inliers.iter().copied().filter(|p| (from..=to).contains(&p.dot(&along)) && (p - centroid).dot(&n).abs() < tol).collect();
        // As many points as the whole plane needs, and a width of the leaf seen that fixes
        // its yaw (a strip of a few centimetres at the image's edge does not).
        let (a, b) = on_leaf.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.dot(&along)), b.max(p.dot(&along))));
        if on_leaf.len() < 50 || b - a < 0.5 * cfg.leaf_window {
            return None;
        }
        PlaneFit::of(&on_leaf, &x_c_k.trans)
    });
    let plane = leaf.as_ref().unwrap_or(&wall);
    Ok(DoorDetection {
        normal: plane.normal,
        plane_point: plane.centroid,
        plane_rms: plane.rms,
        plane_inliers: plane.count,
        normal_sigma: plane.sigma,
        handle_centroid: c,
        handle_ends: [end(lo), end(hi)],
        handle_pixels: count,
        handle_sigma: (var / count as f64).sqrt(),
    })
}

/// A vertical plane fitted by least squares: the covariance's smallest eigenvector, taken
/// horizontal (doors are vertical) and toward the camera.
struct PlaneFit {
    normal: Vector3<f64>,
    centroid: Vector3<f64>,
    /// RMS distance of the points to the plane, m.
    rms: f64,
    /// Angular standard error of the normal, rad.
    sigma: f64,
    count: usize,
}

impl PlaneFit {
    fn of(points: &[Vector3<f64>], camera: &Vector3<f64>) -> Option<PlaneFit> {
        if points.len() < 3 {
            return None;
        }
        let m = points.len() as f64;
        let centroid = points.iter().sum::<Vector3<f64>>() / m;
        let mut cov = Matrix3::zeros();
        for p in points {
            let d = p - centroid;
            cov += d * d.transpose();
        }
        cov /= m;
        let eig = SymmetricEigen::new(cov);
        let (mut imin, mut imax) = (0, 0);
        for i in 1..3 {
            if eig.eigenvalues[i] < eig.eigenvalues[imin] {
                imin = i;
            }
            if eig.eigenvalues[i] > eig.eigenvalues[imax] {
                imax = i;
            }
        }
        let mut n: Vector3<f64> = eig.eigenvectors.column(imin).into();
        n.z = 0.0;
        let n_norm = n.norm();
        if n_norm < 1e-6 {
            return None;
        }
        n /= n_norm;
        if n.dot(&(camera - centroid)) < 0.0 {
            n = -n; // toward the camera
        }
        let lmin = eig.eigenvalues[imin].max(0.0);
        let rms = points.iter().map(|p| (p - centroid).dot(&n).powi(2)).sum::<f64>().sqrt() / m.sqrt();
        let sigma = (lmin / (m * eig.eigenvalues[imax].max(1e-12))).sqrt();
        Some(PlaneFit { normal: n, centroid, rms, sigma, count: points.len() })
    }
}

impl DoorDetection {
    /// The same detection seen from another frame: `x` maps C into that frame (for example
    /// the chair's odometry pose, giving the floor frame F).
    pub fn transformed(&self, x: &Se3) -> DoorDetection {
        DoorDetection {
            normal: x.rot * self.normal,
            plane_point: x.act_point(&self.plane_point),
            handle_centroid: x.act_point(&self.handle_centroid),
            handle_ends: [x.act_point(&self.handle_ends[0]), x.act_point(&self.handle_ends[1])],
            ..*self
        }
    }

    /// The door frame and the grip point from this detection and what is known of the door.
    /// The lever points from its pivot (near the free edge) toward the hinge.
    pub fn frames(&self, m: &DoorModel) -> DoorFrames {
        let push = -self.normal;
        let left = Vector3::z().cross(&push); // seen from the approach side
        // x̂: from the hinge toward the free edge.
        let x = match m.hinge_side {
            HingeSide::Right => left,
            HingeSide::Left => -left,
        };
        let z = x.cross(&push);
        // The blob's end toward the free edge is the pivot.
        let [a, b] = self.handle_ends;
        let (pivot_seen, tip_seen) = if (b - a).dot(&x) > 0.0 { (b, a) } else { (a, b) };
        // Seen points lie on the lever's front face: its axis is `lever_radius` behind.
        let back = push * m.lever_radius;
        let pivot = pivot_seen + back;
        let grip = pivot + (tip_seen - pivot_seen) * m.grip_fraction;
        let hinge = grip - x * m.grip_from_hinge + push * m.grip_standoff;
        let rot = Matrix3::from_columns(&[x, push, z]);
        DoorFrames { door: Se3::new(rot, Vector3::new(hinge.x, hinge.y, 0.0)), grip, pivot }
    }
}
