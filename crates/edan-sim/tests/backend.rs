//! The simulated robot through edan-hw's traits: lifecycle, limits and rejection as the
//! real devices do them, the analog fault stop, the depth camera, the grasp, and
//! bit-identical determinism.

use edan_hw::*;
use edan_model::{Data, Model, ReferenceFrame, compute_frame_jacobian, forward_kinematics, update_frame_placement};
use edan_sim::backend::SimRobot;
use edan_sim::scene::Scene;
use edan_sim::world::SimWorld;

fn scene(name: &str) -> Scene {
    Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes").join(name)).unwrap()
}

fn robot(name: &str) -> SimRobot {
    let mut r = SimRobot::new(SimWorld::new(scene(name)).unwrap());
    r.configure().unwrap();
    r
}

#[test]
fn lifecycle_gates_writes_and_activation_releases_the_brakes() {
    let mut r = SimRobot::new(SimWorld::new(scene("open_floor.toml")).unwrap());
    assert!(r.read_arm().is_err(), "reads need configure");
    r.configure().unwrap();
    assert!(r.read_arm().unwrap().status & arm_status::BRAKED != 0);
    let e = r.write_arm(&ArmCommand::default()).unwrap_err().to_string();
    assert!(e.contains("write") && e.contains("Inactive"), "{e}");
    r.activate().unwrap();
    assert_eq!(r.read_arm().unwrap().status & arm_status::BRAKED, 0);
    assert!(r.activate().is_err(), "activate twice");
    r.deactivate().unwrap();
    assert!(r.read_arm().unwrap().status & arm_status::BRAKED != 0);
}

#[test]
fn torque_commands_are_clamped_to_limits_and_non_finite_ones_brake_the_arm() {
    let mut r = robot("open_floor.toml");
    r.activate().unwrap();
    let mut cmd = ArmCommand::default();
    cmd.tau[1] = 500.0;
    cmd.tau[6] = -90.0;
    let rep = r.write_arm(&cmd).unwrap();
    assert!(rep.clamped && !rep.rejected);
    assert_eq!(r.applied_tau[1], 176.0);
    assert_eq!(r.applied_tau[6], -38.0);
    assert!(r.read_arm().unwrap().status & arm_status::CLAMPED != 0);
    cmd.tau[3] = f64::NAN;
    let rep = r.write_arm(&cmd).unwrap();
    assert!(rep.rejected);
    let before = r.read_arm().unwrap().q;
    for _ in 0..500 {
        r.step();
    }
    let s = r.read_arm().unwrap();
    assert!(s.status & arm_status::BRAKED != 0 && s.status & arm_status::REJECTED != 0);
    let moved = s.q.iter().zip(before).map(|(a, b)| (a - b).abs()).fold(0.0, f64::max);
    assert!(moved < 1e-3, "a braked arm moved {moved} rad");
    assert!(s.tau_sensed.iter().all(|t| t.is_finite()));
}

#[test]
fn encoders_are_quantized_counts_and_arm_angles_are_quantized_to_the_resolution() {
    let mut r = robot("open_floor.toml");
    r.activate().unwrap();
    let e0 = r.read_encoders().unwrap();
    r.write_analog(&AnalogCommand { stamp: Stamp::default(), volts: [6.0 + 0.6, 6.0], ..Default::default() }).unwrap();
    for _ in 0..2000 {
        r.step();
    }
    let e1 = r.read_encoders().unwrap();
    assert!(e1.counts[0].wrapping_sub(e0.counts[0]) as i32 > 100, "the wheels turned");
    let q = r.read_arm().unwrap().q;
    let res = 0.01f64.to_radians();
    for x in q {
        assert!(((x / res) - (x / res).round()).abs() < 1e-6);
    }
}

#[test]
fn leaving_the_analog_band_faults_the_chair_until_reset() {
    let mut r = robot("open_floor.toml");
    r.activate().unwrap();
    r.write_analog(&AnalogCommand { stamp: Stamp::default(), volts: [7.2, 6.0], ..Default::default() }).unwrap();
    for _ in 0..1500 {
        r.step();
    }
    assert!(r.sim.ground_truth().chair_eta[0] > 0.3);
    let st = r.write_analog(&AnalogCommand { stamp: Stamp::default(), volts: [9.5, 6.0], ..Default::default() }).unwrap();
    assert_eq!(st[0], AnalogStatus::Fault);
    r.step(); // the power module samples the port once per tick
    r.write_analog(&AnalogCommand { stamp: Stamp::default(), volts: [7.2, 6.0], ..Default::default() }).unwrap();
    for _ in 0..1500 {
        r.step();
    }
    assert!(r.faulted() && r.sim.ground_truth().chair_eta[0].abs() < 0.02, "fault stop");
    r.reset_fault().unwrap();
    for _ in 0..1000 {
        r.step();
    }
    assert!(r.sim.ground_truth().chair_eta[0] > 0.2, "drives again after reset");
    let st = r.write_analog(&AnalogCommand { stamp: Stamp::default(), volts: [f64::NAN, 6.0], ..Default::default() }).unwrap();
    assert_eq!(st[0], AnalogStatus::Fault);
}

#[test]
fn depth_camera_sees_the_door_at_its_distance_at_30_hz() {
    let mut r = robot("door.toml");
    let mut img = DepthImage::boxed();
    let mut frames = 0;
    let mut first = None;
    for _ in 0..200 {
        if r.read_depth(&mut img).unwrap() {
            frames += 1;
            first.get_or_insert(img.stamp.tick);
        }
        r.step();
    }
    assert_eq!(frames, 6, "30 Hz over 0.2 s");
    assert_eq!((img.width, img.height), (320, 240));
    // Optical axis: pitched 15° down from 1.25 m, the leaf's face at x = 3.03, the camera
    // at x = 1.2 + 0.25: depth ≈ 1.58 / cos 15°.
    let c = img.at(160, 120) as f64;
    let expect = (3.03 - 1.45) / 15f64.to_radians().cos();
    assert!((c - expect).abs() < 0.05, "centre depth {c}, expected {expect}");
    let valid = img.depth_m[..320 * 240].iter().filter(|d| **d > 0.0).count();
    assert!(valid > 320 * 240 / 2, "most pixels see something ({valid})");
}

/// Damped least squares on the arm model (root at C): joint angles that put the tcp at
/// `target` (chair frame).
fn reach(model: &Model, target: nalgebra::Vector3<f64>, q0: &[f64]) -> Vec<f64> {
    let mut d = Data::new(model);
    let ee = model.frame_id("tcp").unwrap();
    let mut q = q0.to_vec();
    let mut j = nalgebra::Matrix6xX::zeros(model.nv());
    for _ in 0..400 {
        forward_kinematics(model, &mut d, &q);
        let x = update_frame_placement(model, &mut d, ee);
        let e = target - x.trans;
        if e.norm() < 1e-5 {
            break;
        }
        compute_frame_jacobian(model, &mut d, ee, ReferenceFrame::LocalWorldAligned, &mut j);
        let jp = j.rows(0, 3).clone_owned();
        let dq = jp.transpose() * (&jp * jp.transpose() + nalgebra::Matrix3::identity() * 1e-3).try_inverse().unwrap() * e;
        for k in 0..q.len() {
            q[k] = (q[k] + dq[k]).clamp(model.joints[k + 1].lower, model.joints[k + 1].upper);
        }
    }
    q
}

#[test]
fn the_hand_grasps_the_handle_only_when_closed_on_it_and_lets_go_when_opened() {
    let mut sc = scene("door.toml");
    sc.camera.enabled = false;
    sc.robot.start = [2.35, 0.3, 0.0];
    let w = SimWorld::new(sc).unwrap();
    let grip = w.door.as_ref().unwrap().grip_point(&w.world);
    let arm = Model::from_urdf_file_with(edan_model::edan::default_urdf_path().unwrap(), &edan_model::edan::arm_options()).unwrap();
    let target = nalgebra::Vector3::new(grip.x - 2.35, grip.y - 0.3, grip.z);
    // From the door task's reach posture: the arm across to the handle, clear of the chair
    // and the user (from a folded start the solution lay through the chair's volumes).
    let q = reach(&arm, target, &[0.3, -1.66, 2.01, 0.91, 0.69, 0.46, -0.91, 1.44]);
    let mut w = w;
    let mut q_all = vec![0.0; w.robot.model.nv()];
    for k in 0..8 {
        q_all[w.map.arm[k] - 1] = q[k];
    }
    let xi = w.robot.root_state().0;
    w.robot.set_state(&mut w.world, xi, &q_all);
    let ee = w.ee_pose().trans;
    assert!(((ee.x - grip.x).powi(2) + (ee.y - grip.y).powi(2) + (ee.z - grip.z).powi(2)).sqrt() < 0.01, "IK reached the grip");
    let mut r = SimRobot::new(w);
    r.configure().unwrap();
    r.activate().unwrap();
    r.write_hand(&HandCommand { stamp: Stamp::default(), grasp: GraspCommand::Close as u8, reserved: [0; 7] }).unwrap();
    assert_eq!(GraspState::from_u8(r.read_hand().unwrap().state), Some(GraspState::Holding));
    // Held: the grasp is a compliant hold at the tcp. The arm in gravity compensation (from
    // edan-model) with light joint damping, a 40 N downward push on the hand presses the
    // lever through the grasp past the latch's release angle (the return spring there is
    // 2.1 N·m, 23 N across the lever at the grip; the hand turns with the lever, the hold
    // carrying under 1 N·m of torque; 30 N came to rest at 29°).
    let mut d = Data::new(&arm);
    let hand_body = r.sim.robot.bodies[r.sim.robot.model.frames[r.sim.ee_frame].parent];
    let mut lever_max: f64 = 0.0;
    for _ in 0..1500 {
        let s = r.read_arm().unwrap();
        let g = edan_model::gravity(&arm, &mut d, &s.q).clone();
        let mut cmd = ArmCommand::default();
        for k in 0..8 {
            cmd.tau[k] = g[k] - 2.0 * s.dq[k];
        }
        r.write_arm(&cmd).unwrap();
        let p = r.sim.ee_pose().trans;
        r.sim.external_forces =
            vec![(hand_body, rapier3d_f64::math::Vector::new(0.0, 0.0, -40.0), rapier3d_f64::math::Vector::new(p.x, p.y, p.z))];
        r.step();
        lever_max = lever_max.max(r.sim.ground_truth().handle_angle);
    }
    r.sim.external_forces.clear();
    let gt = r.sim.ground_truth();
    println!("lever pressed to {:.1}°, latched {}, hold torque {:.2} N·m", lever_max.to_degrees(), gt.latched, gt.hand_torque);
    assert!(gt.chair_contact_force == 0.0 && gt.user_contact_force == 0.0, "the arm should be clear of the chair and the user");
    assert!(lever_max.to_degrees() > 31.0 && gt.latched == 0, "the lever reached only {:.1}°", lever_max.to_degrees());
    assert!(r.sim.grasp_anchors().is_some(), "held: the hold has its anchors");
    r.write_hand(&HandCommand { stamp: Stamp::default(), grasp: GraspCommand::Open as u8, reserved: [0; 7] }).unwrap();
    // The fingers take their opening time: the lever is held until they are open.
    assert_eq!(GraspState::from_u8(r.read_hand().unwrap().state), Some(GraspState::Holding));
    let open_steps = (r.sim.scene.grasp.open_time / r.sim.scene.sim.dt).round() as usize;
    for _ in 0..open_steps + 1 {
        r.step();
    }
    assert_eq!(GraspState::from_u8(r.read_hand().unwrap().state), Some(GraspState::Open));
    assert!(r.sim.grasp_anchors().is_none(), "opening lets go of the lever");
    r.step();
    assert_eq!(r.sim.grasp_force, rapier3d_f64::math::Vector::ZERO, "an open hand carries no hold force");
    // Closing with the hand away from the handle grasps nothing.
    let mut cmd = ArmCommand::default();
    cmd.tau[2] = 30.0;
    r.write_arm(&cmd).unwrap();
    for _ in 0..300 {
        r.step();
    }
    r.write_hand(&HandCommand { stamp: Stamp::default(), grasp: GraspCommand::Close as u8, reserved: [0; 7] }).unwrap();
    assert_eq!(GraspState::from_u8(r.read_hand().unwrap().state), Some(GraspState::ClosedEmpty));
    let bad = r.write_hand(&HandCommand { stamp: Stamp::default(), grasp: 9, reserved: [0; 7] }).unwrap();
    assert!(bad.rejected);
}

fn trajectory(seed: u64) -> (Vec<[u64; 6]>, Vec<u32>) {
    let mut sc = scene("door.toml");
    sc.sim.seed = seed;
    let mut r = SimRobot::new(SimWorld::new(sc).unwrap());
    r.configure().unwrap();
    r.activate().unwrap();
    let mut img = DepthImage::boxed();
    let mut out = Vec::new();
    let mut depth_bits = Vec::new();
    for k in 0..1500u64 {
        let t = k as f64 * 1e-3;
        r.write_analog(&AnalogCommand {
            stamp: r.stamp(),
            volts: [6.0 + 0.8 * (1.0 + t).sin(), 6.0 + 0.5 * (2.0 * t).cos()],
            ..Default::default()
        })
        .unwrap();
        let s = r.read_arm().unwrap();
        let mut cmd = ArmCommand::default();
        for j in 0..8 {
            cmd.tau[j] = 2.0 * (t + j as f64).sin() + 0.01 * s.tau_sensed[j];
        }
        r.write_arm(&cmd).unwrap();
        if r.read_depth(&mut img).unwrap() {
            depth_bits.extend(img.depth_m[..320 * 240].iter().step_by(97).map(|d| d.to_bits()));
        }
        r.step();
        let g = r.sim.ground_truth();
        out.push([
            g.chair[0].to_bits(),
            g.chair[1].to_bits(),
            g.chair[2].to_bits(),
            g.ee[0].to_bits(),
            g.ee[2].to_bits(),
            s.tau_sensed[0].to_bits(),
        ]);
    }
    (out, depth_bits)
}

#[test]
fn same_scene_commands_and_seed_give_bit_identical_states() {
    let (a, da) = trajectory(7);
    let (b, db) = trajectory(7);
    assert!(a == b, "two runs with the same seed differ");
    assert!(da == db, "depth images differ");
    let (c, _) = trajectory(8);
    assert!(a != c, "a different seed must change the sensor noise");
}
