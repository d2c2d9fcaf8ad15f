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
    detect_in_scene(scene(name), start, seed, &PerceptionConfig::default())
}

/// Render one image of `sc` from the chair at `start` and detect the door in it with `cfg`.
fn detect_in_scene(
    mut sc: edan_sim::scene::Scene,
    start: [f64; 3],
    seed: u64,
    cfg: &PerceptionConfig,
) -> (Result<DoorDetection, PerceptionError>, SimWorld, Box<edan_hw::DepthImage>) {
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
    let det = detect_door(&img.depth_m, img.width, img.height, &k, &se3_from(&img.x_camera_in_chair), cfg);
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

/// The packaged door's leaf sits in its wall like real leaves in their frames: its face 1 cm
/// behind the wall's (a 4 cm leaf centred on the hinge line of a 6 cm wall). A plane through
/// wall and leaf together tilts with how much of each the camera sees; told the hinge side,
/// perception fits the leaf beside the lever, and the door's yaw is the leaf's. Tested on the
/// packaged door and on its mirror image (hinge on the left), from the start of the door task
/// and from 1.15 m before the door, where the view of the wall is uneven.
#[test]
fn the_door_plane_is_the_leaf_s_own_on_either_hinge_side() {
    let right = scene("door.toml");
    // The mirror image about the door's centre line y = c (the free edge's wall and the
    // hinge's swap sides; the lever is placed by the simulator from the free edge).
    let mut left = right.clone();
    let d = left.door.as_mut().unwrap();
    let c = d.hinge[1] + 0.5 * d.width * d.along[1];
    d.hinge[1] = 2.0 * c - d.hinge[1];
    d.along[1] = -d.along[1];
    d.opening_sign = -d.opening_sign;
    for w in &mut left.walls {
        w.center[1] = 2.0 * c - w.center[1];
    }
    // Chair poses: the task's start, and the second look's (the chair centred on the
    // passage 1.15 m before the hinge line), a little turned either way.
    for (side, sc, y_mirror) in [(HingeSide::Right, &right, None), (HingeSide::Left, &left, Some(c))] {
        let mirror = |p: [f64; 3]| match y_mirror {
            Some(c) => [p[0], 2.0 * c - p[1], -p[2]],
            None => p,
        };
        let m = DoorModel { hinge_side: side, ..model() };
        for (start, seed) in [([1.2, 0.0, 0.0], 5), ([1.9, 0.29, 0.017], 6), ([1.9, 0.29, -0.05], 7)] {
            let start = mirror(start);
            let cfg = PerceptionConfig { hinge_side: Some(side), ..Default::default() };
            let (det, w, _) = detect_in_scene(sc.clone(), start, seed, &cfg);
            let (whole, _, _) = detect_in_scene(sc.clone(), start, seed, &PerceptionConfig::default());
            let det_f = det.unwrap_or_else(|e| panic!("{side:?} from {start:?}: {e}")).transformed(&w.chair_pose());
            let whole_f = whole.unwrap().transformed(&w.chair_pose());
            let err = |d: &DoorDetection| d.normal.dot(&-Vector3::x()).clamp(-1.0, 1.0).acos();
            let frames = det_f.frames(&m);
            let g = w.door.as_ref().unwrap().grip_point(&w.world);
            let grip_err = (frames.grip - Vector3::new(g.x, g.y, g.z)).norm();
            println!(
                "{side:?} from {start:?}: leaf normal {:.2} mrad off (wall and leaf together: {:.2} mrad), grip {:.1} mm",
                err(&det_f) * 1e3,
                err(&whole_f) * 1e3,
                grip_err * 1e3
            );
            // 3 mrad: 2.4 mm at the grip point's 0.79 m from the hinge, a quarter of the
            // centimetre the hand's grasp tolerates; the depth noise alone allows ~0.2 mrad.
            assert!(err(&det_f) < 3e-3, "{side:?} from {start:?}: the leaf's normal is {:.2} mrad off", err(&det_f) * 1e3);
            assert!(grip_err < 0.02, "{side:?} from {start:?}: grip {:?} vs truth {g:?}", frames.grip);
            // x̂ of D runs from the hinge toward the free edge.
            let toward_free = Vector3::new(d_along(sc)[0], d_along(sc)[1], 0.0);
            assert!(frames.door.rot.column(0).dot(&toward_free) > 0.99, "{side:?}: door frame {:?}", frames.door.rot);
        }
    }
}

fn d_along(sc: &edan_sim::scene::Scene) -> [f64; 2] {
    sc.door.as_ref().unwrap().along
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
