//! Door perception against the simulator's ground truth: the plane, the handle's grip point
//! and the hinge from rendered depth images, from several chair poses.

use edan_control::perception::*;
use edan_model::Se3;
use edan_sim::world::SimWorld;
use nalgebra::{Matrix3, Vector3};

fn scene(name: &str) -> edan_sim::scene::Scene {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes").join(name);
    edan_sim::scene::Scene::load(p).unwrap()
}

fn se3_from(m: &[f64; 16]) -> Se3 {
    let rot = Matrix3::from_fn(|r, c| m[c * 4 + r]);
    Se3::new(rot, Vector3::new(m[12], m[13], m[14]))
}

fn model() -> DoorModel {
    DoorModel { hinge_side: HingeSide::Right, grip_from_hinge: 0.789, grip_standoff: 0.08, grip_fraction: 0.7, lever_radius: 0.012 }
}

/// Render one image from the chair at `start` and detect the door in it.
fn detect_from(name: &str, start: [f64; 3], seed: u64) -> (Result<DoorDetection, PerceptionError>, SimWorld, Box<edan_hw::DepthImage>) {
    let mut sc = scene(name);
    sc.camera.enabled = true;
    sc.robot.start = start;
    sc.sim.seed = seed;
    let mut w = SimWorld::new(sc).unwrap();
    let mut img = edan_hw::DepthImage::boxed();
    w.step(); // the query pipeline sees the colliders after a first step
    while !w.render_depth_if_due(&mut img) {
        w.step();
    }
    let k = Pinhole { fx: img.intrinsics.fx, fy: img.intrinsics.fy, cx: img.intrinsics.cx, cy: img.intrinsics.cy };
    let det = detect_door(&img.depth_m, img.width, img.height, &k, &se3_from(&img.x_camera_in_chair), &PerceptionConfig::default());
    (det, w, img)
}

#[test]
fn the_door_plane_handle_and_hinge_match_the_simulated_door() {
    for (start, seed) in [([1.2, 0.0, 0.0], 1), ([1.5, 0.25, 0.12], 2), ([1.0, -0.2, -0.15], 3), ([1.8, 0.3, 0.0], 4)] {
        let (det, w, _) = detect_from("door.toml", start, seed);
        let det = det.unwrap_or_else(|e| panic!("from {start:?}: {e}"));
        let x_fc = w.chair_pose();
        let det_f = det.transformed(&x_fc);
        let frames = det_f.frames(&model());
        let d = w.door.as_ref().unwrap();
        let g = d.grip_point(&w.world);
        let grip_err = (frames.grip - Vector3::new(g.x, g.y, g.z)).norm();
        let hinge_err = (frames.door.trans.xy() - nalgebra::Vector2::new(d.cfg.hinge[0], d.cfg.hinge[1])).norm();
        // The closed leaf's normal toward the approach side is −x of the floor.
        let normal_err = det_f.normal.dot(&-Vector3::x()).clamp(-1.0, 1.0).acos();
        println!(
            "from {start:?}: grip error {:.1} mm (σ {:.1} mm, {} px), hinge {:.1} mm, normal {:.2}° (σ {:.2}°), plane rms {:.1} mm, {} inliers",
            grip_err * 1e3,
            det.handle_sigma * 1e3,
            det.handle_pixels,
            hinge_err * 1e3,
            normal_err.to_degrees(),
            det.normal_sigma.to_degrees(),
            det.plane_rms * 1e3,
            det.plane_inliers
        );
        assert!(grip_err < 0.02, "grip {:?} vs truth {g:?}", frames.grip);
        assert!(hinge_err < 0.05, "hinge {:?}", frames.door.trans);
        assert!(normal_err < 2f64.to_radians());
        // The door frame's axes: x̂ toward the free edge (+y of the floor for this door),
        // ŷ the push direction, opening about ẑ = −z.
        assert!(frames.door.rot.column(0).dot(&Vector3::y()) > 0.99);
        assert!(frames.door.rot.column(2).dot(&Vector3::z()) < -0.99);
    }
}

#[test]
fn no_door_or_a_broken_image_is_an_error_not_a_guess() {
    let (det, _, mut img) = detect_from("open_floor.toml", [0.0, 0.0, 0.0], 1);
    assert!(det.is_err(), "an open floor has no door: {det:?}");
    let k = Pinhole { fx: img.intrinsics.fx, fy: img.intrinsics.fy, cx: img.intrinsics.cx, cy: img.intrinsics.cy };
    let x = se3_from(&img.x_camera_in_chair);
    for v in img.depth_m.iter_mut() {
        *v = f32::NAN;
    }
    let e = detect_door(&img.depth_m, img.width, img.height, &k, &x, &PerceptionConfig::default()).unwrap_err();
    assert!(matches!(e, PerceptionError::TooFewPoints(0)), "{e}");
    let e = detect_door(&img.depth_m[..10], img.width, img.height, &k, &x, &PerceptionConfig::default()).unwrap_err();
    assert!(e.to_string().contains("needs"), "{e}");
    let bad = Pinhole { fx: f64::NAN, ..k };
    assert!(detect_door(&img.depth_m, img.width, img.height, &bad, &x, &PerceptionConfig::default()).is_err());
}
