//! The depth camera's culled ray caster against Rapier's own query pipeline (the oracle):
//! the same depth in every pixel (to 1 µm), from poses that put the door, the open leaf, the walls,
//! the arm and the chair's own parts in view, half in view and behind the camera.

use edan_model::Se3;
use edan_sim::rng::SimRng;
use edan_sim::world::SimWorld;
use nalgebra::{Rotation3, Vector3};
use rapier3d_f64::prelude::*;

fn world() -> SimWorld {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/door.toml");
    let mut s = edan_sim::scene::Scene::load(p).unwrap();
    s.camera.noise_at_1m = 0.0;
    SimWorld::new(s).unwrap()
}

/// The image Rapier's query pipeline gives: the nearest hit over its BVH, per pixel.
fn reference(w: &SimWorld, x_c: &Se3) -> Vec<f32> {
    let cam = w.camera.as_ref().unwrap();
    let x = x_c.mul(&cam.x_k_in_c);
    let rot = nalgebra::UnitQuaternion::from_matrix(&x.rot);
    let q = Rotation::from_xyzw(rot.i, rot.j, rot.k, rot.w);
    let t = Vector::new(x.trans.x, x.trans.y, x.trans.z);
    let qp = w.world.broad_phase.as_query_pipeline(
        w.world.narrow_phase.query_dispatcher(),
        &w.world.bodies,
        &w.world.colliders,
        QueryFilter::default(),
    );
    let (k, c) = (cam.k, &cam.cfg);
    let mut out = Vec::new();
    for v in 0..c.height {
        for u in 0..c.width {
            let d = Vector::new((u as f64 - k.cx) / k.fx, (v as f64 - k.cy) / k.fy, 1.0);
            let n = d.length();
            let ray = Ray::new(t, q * (d / n));
            let mut z = 0.0f32;
            if let Some((_, toi)) = qp.cast_ray(&ray, c.max_range * n, true) {
                let depth = toi / n;
                if depth >= c.min_range && depth <= c.max_range {
                    z = depth as f32;
                }
            }
            out.push(z);
        }
    }
    out
}

fn chair(x: f64, y: f64, yaw: f64) -> Se3 {
    Se3::new(*Rotation3::from_axis_angle(&Vector3::z_axis(), yaw).matrix(), Vector3::new(x, y, 0.0))
}

#[test]
fn the_culled_image_is_the_query_pipelines_in_every_pixel() {
    let mut w = world();
    // Open the leaf 40° so that its edge, face and lever are seen obliquely.
    if let Some(d) = &mut w.door {
        d.set_open(&mut w.world, 0.7);
    }
    w.step(); // the broad phase holds the colliders after a first step
    let mut img = edan_hw::DepthImage::boxed();
    let mut rng = SimRng::new(3);
    let poses = [
        chair(1.2, 0.0, 0.0),   // the packaged start: the closed door ahead
        chair(2.3, -0.2, 0.3),  // close to the leaf, turned
        chair(2.85, 0.9, 0.0),  // the wall beside the opening fills the view, partly nearer than min range
        chair(2.0, 0.0, 2.6),   // turned away from the door: the room's empty side
        chair(2.6, -0.6, -1.2), // the leaf's edge across the image
        chair(2.95, 0.0, 0.0),  // in the opening: walls on both sides, straddling the camera plane
    ];
    let mut hits = 0;
    for (i, x_c) in poses.iter().enumerate() {
        let mut cam = w.camera.take().unwrap();
        cam.render(&w.world, x_c, &mut rng, edan_hw::Stamp::default(), &mut img);
        w.camera = Some(cam);
        let want = reference(&w, x_c);
        let got = &img.depth_m[..want.len()];
        // The caster turns each ray into the collider's frame by a matrix, the pipeline by a
        // quaternion: the depths agree to rounding, hits and misses exactly.
        let bad: Vec<usize> = (0..want.len()).filter(|&p| (got[p] > 0.0) != (want[p] > 0.0) || (got[p] - want[p]).abs() > 1e-6).collect();
        assert!(bad.is_empty(), "pose {i}: {} pixels differ, first at {} ({} vs {})", bad.len(), bad[0], got[bad[0]], want[bad[0]]);
        hits += want.iter().filter(|z| **z > 0.0).count();
    }
    assert!(hits > 320 * 240, "the poses see something ({hits} pixels over {} images)", poses.len());
}
