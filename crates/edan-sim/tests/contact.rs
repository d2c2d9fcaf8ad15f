//! Compliant contact and the physical grasp against statics and against their stated
//! envelopes: a closer pressing the leaf on the chair, the hand's capture range, breakaway,
//! an open hand bumping the lever.

use edan_hw::GraspState;
use edan_sim::rapier::math::Vector;
use edan_sim::scene::Scene;
use edan_sim::world::SimWorld;

fn scene(name: &str) -> Scene {
    Scene::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes").join(name)).unwrap()
}

#[test]
fn a_closer_presses_the_leaf_on_the_chair_with_its_torque_over_the_lever_arm() {
    // The leaf open at 1.7 rad, a 25 N·m closer, a frictionless hinge; the chair parked so that
    // its rear-left vertical edge stands in the leaf's sweep at 1.5 rad, 0.6 m from the hinge.
    // At rest the leaf's moment balance is the closer's torque T(θ) = 25 (1 − θ / 2 θ_max)
    // against the contact force times its arm about the hinge axis.
    let mut sc = scene("door.toml");
    sc.camera.enabled = false;
    let d = sc.door.as_mut().unwrap();
    d.closer_torque = 25.0;
    d.hinge_friction = 0.0;
    let (hinge, max_angle) = ([d.hinge[0], d.hinge[1]], d.max_angle);
    let theta_c: f64 = 1.5;
    // Leaf direction at θ (opening_sign −1 about z from `along` = +y): (sin θ, cos θ).
    let (dir, close) = ([theta_c.sin(), theta_c.cos()], [-theta_c.cos(), theta_c.sin()]);
    let q = [hinge[0] + 0.6 * dir[0] + 0.002 * close[0], hinge[1] + 0.6 * dir[1] + 0.002 * close[1]];
    let phi = close[1].atan2(close[0]) + 0.35;
    let corner = [-0.625, 0.32]; // rear-left edge of the chair's box in C
    let (s, c) = phi.sin_cos();
    sc.robot.start = [q[0] - (c * corner[0] - s * corner[1]), q[1] - (s * corner[0] + c * corner[1]), phi];
    let mut w = SimWorld::new(sc).unwrap();
    let door = w.door.as_mut().unwrap();
    door.set_open(&mut w.world, 1.7);
    let mut f_hist = Vec::new();
    for _ in 0..6000 {
        w.step();
        f_hist.push(w.ground_truth().door_contact_force);
    }
    let gt = w.ground_truth();
    let theta = gt.door_angle;
    let torque = 25.0 * (1.0 - 0.5 * (theta / max_angle).min(1.0));
    // The contact's arm: the chair's corner from the hinge axis, where the leaf now rests.
    let xc = w.chair_pose();
    let p = xc.act_point(&nalgebra::Vector3::new(corner[0], corner[1], 0.4));
    let arm = (p.x - hinge[0]).hypot(p.y - hinge[1]);
    let expected = torque / arm;
    let f = f_hist[f_hist.len() - 500..].iter().sum::<f64>() / 500.0;
    let peak = f_hist.iter().copied().fold(0.0, f64::max);
    println!(
        "leaf at rest at {theta:.3} rad on the chair: contact {f:.2} N (single-tick peak {peak:.1} N), closer {torque:.2} N·m over {arm:.3} m = {expected:.2} N"
    );
    assert!((theta - theta_c).abs() < 0.05, "the leaf should rest on the chair's edge near {theta_c} rad, at {theta}");
    assert!((f - expected).abs() < 0.1 * expected, "contact {f} N against {expected} N");
    // The single-tick impact: the leaf arrives at most at the hydraulics' terminal speed under
    // the strongest closer torque, ω = 25 / c; an undamped spring stopping the leaf's
    // effective mass I / r² at that speed peaks at v √(k m). Stiffness: the door and chair
    // materials in series.
    let c = &w.scene.contact;
    let k = c.door.stiffness * c.chair.stiffness / (c.door.stiffness + c.chair.stiffness);
    let d = w.scene.door.as_ref().unwrap();
    let inertia = d.mass * d.width * d.width / 3.0;
    let v = 25.0 / d.closer_damping * arm;
    let bound = v * (k * inertia / (arm * arm)).sqrt() + expected;
    println!("impact bound {bound:.0} N (edge speed {v:.2} m/s, k {k:.0} N/m, m_eff {:.1} kg)", inertia / (arm * arm));
    assert!(peak < bound, "single-tick contact {peak} N above the impact bound {bound} N");
}

/// The door scene with the arm's tcp at `offset` from the lever's grip point, the approach
/// axis along the push direction tilted by `tilt` about the vertical.
fn hand_near_lever(offset: [f64; 3], tilt: f64) -> SimWorld {
    let mut sc = scene("door.toml");
    sc.camera.enabled = false;
    sc.robot.start = [2.35, 0.3, 0.0];
    sc.robot.joint_friction = [0.0; 8];
    let w = SimWorld::new(sc).unwrap();
    let grip = w.door.as_ref().unwrap().grip_point(&w.world);
    let target = nalgebra::Vector3::new(grip.x - 2.35 + offset[0], grip.y - 0.3 + offset[1], grip.z + offset[2]);
    let mut w = w;
    let q = ik(target, tilt);
    let xi = w.robot.root_state().0;
    let mut q_all = vec![0.0; w.robot.model.nv()];
    for k in 0..8 {
        q_all[w.map.arm[k] - 1] = q[k];
    }
    w.robot.set_state(&mut w.world, xi, &q_all);
    w
}

/// Damped least squares on the arm model: tcp at `target` (chair frame), approach axis (tcp z)
/// horizontal along +x turned by `tilt` about z.
fn ik(target: nalgebra::Vector3<f64>, tilt: f64) -> [f64; 8] {
    use edan_model::{Data, Model, ReferenceFrame, compute_frame_jacobian, forward_kinematics, update_frame_placement};
    let arm = Model::from_urdf_file_with(edan_model::edan::default_urdf_path().unwrap(), &edan_model::edan::arm_options()).unwrap();
    let fid = arm.frame_id("tcp").unwrap();
    let mut d = Data::new(&arm);
    // From the door task's reach posture: the arm across, clear of the chair and the user.
    let mut q = [0.3, -1.66, 2.01, 0.91, 0.69, 0.46, -0.91, 1.44];
    let mut j = nalgebra::Matrix6xX::zeros(8);
    let z_d = nalgebra::Vector3::new(tilt.cos(), tilt.sin(), 0.0);
    for _ in 0..400 {
        forward_kinematics(&arm, &mut d, &q);
        let x = update_frame_placement(&arm, &mut d, fid);
        let z = x.rot.column(2).into_owned();
        let e_p = target - x.trans;
        let e_r = z.cross(&z_d);
        compute_frame_jacobian(&arm, &mut d, fid, ReferenceFrame::LocalWorldAligned, &mut j);
        let mut e = nalgebra::DVector::zeros(6);
        for k in 0..3 {
            e[k] = e_p[k];
            e[3 + k] = e_r[k];
        }
        // Only the approach axis is constrained in orientation (rotation about z is free).
        let mut jr = j.clone();
        for c in 0..8 {
            let w_ = nalgebra::Vector3::new(j[(3, c)], j[(4, c)], j[(5, c)]);
            let wz = w_ - z * z.dot(&w_);
            jr[(3, c)] = wz.x;
            jr[(4, c)] = wz.y;
            jr[(5, c)] = wz.z;
        }
        let jt = jr.transpose();
        let dq = &jt * (&jr * &jt + nalgebra::DMatrix::identity(6, 6) * 1e-4).lu().solve(&e).unwrap();
        for k in 0..8 {
            q[k] += 0.5 * dq[k];
        }
    }
    q
}

fn close_hand(w: &mut SimWorld) -> GraspState {
    w.set_hand(true);
    w.grasp
}

#[test]
fn the_hand_holds_the_lever_only_inside_its_capture_envelope() {
    // On the lever's axis, the palm on the lever's near face (12 mm before the axis): held.
    let mut w = hand_near_lever([-0.012, 0.0, 0.0], 0.0);
    assert_eq!(close_hand(&mut w), GraspState::Holding);
    // 22 mm before the axis (the palm 10 mm off the face): inside the 25 mm range, held.
    let mut w = hand_near_lever([-0.022, 0.0, 0.0], 0.0);
    assert_eq!(close_hand(&mut w), GraspState::Holding);
    // 35 mm off, or 3 cm above the lever: the fingers close on nothing.
    let mut w = hand_near_lever([-0.035, 0.0, 0.0], 0.0);
    assert_eq!(close_hand(&mut w), GraspState::ClosedEmpty);
    let mut w = hand_near_lever([-0.012, 0.0, 0.03], 0.0);
    assert_eq!(close_hand(&mut w), GraspState::ClosedEmpty);
    // Beyond the lever's free end: nothing to hold.
    let mut w2 = hand_near_lever([-0.012, -0.12, 0.0], 0.0);
    assert_eq!(close_hand(&mut w2), GraspState::ClosedEmpty);
    // The approach axis 30° out of the lever's perpendicular plane (the tolerance is 20°):
    // the fingers close across the lever's edge, not around it.
    let mut w = hand_near_lever([-0.012, 0.0, 0.0], 30f64.to_radians());
    assert_eq!(close_hand(&mut w), GraspState::ClosedEmpty);
    let mut w = hand_near_lever([-0.012, 0.0, 0.0], 12f64.to_radians());
    assert_eq!(close_hand(&mut w), GraspState::Holding);
}

#[test]
fn a_pull_beyond_the_breakaway_force_slips_the_lever_out_of_the_hand() {
    let mut w = hand_near_lever([-0.012, 0.0, 0.0], 0.0);
    assert_eq!(close_hand(&mut w), GraspState::Holding);
    let hand = w.robot.bodies[w.hand_body];
    let breakaway = w.scene.grasp.breakaway_force;
    // Pull the hand back (−x, away from the door) with a growing force; the arm is braked.
    let mut held_at = 0.0;
    for k in 0..3000 {
        let f = 0.2 * k as f64; // N, +0.2 N per ms
        let p = w.ee_pose().trans;
        w.external_forces = vec![(hand, Vector::new(-f, 0.0, 0.0), Vector::new(p.x, p.y, p.z))];
        w.step();
        if w.grasp != GraspState::Holding {
            break;
        }
        held_at = w.grasp_force.length();
    }
    println!("the hold carried up to {held_at:.1} N, then slipped (breakaway {breakaway} N)");
    assert_eq!(w.grasp, GraspState::ClosedEmpty, "the lever slips out");
    assert!(held_at > 0.8 * breakaway && held_at <= breakaway, "held to {held_at} N");
}

#[test]
fn an_open_hand_pushed_into_the_lever_meets_it() {
    // The open hand's palm 1 cm into the lever's face: a contact force on the hand and the
    // lever, counted as hand–door contact.
    let mut w = hand_near_lever([-0.002, 0.0, 0.0], 0.0);
    w.step();
    let gt = w.ground_truth();
    println!("open palm 10 mm into the lever: hand–door contact {:.1} N", gt.hand_door_contact_force);
    assert!(gt.hand_door_contact_force > 10.0, "the open hand and the lever should collide");
    // And 3 cm before it: nothing.
    let mut w = hand_near_lever([-0.045, 0.0, 0.0], 0.0);
    w.step();
    assert_eq!(w.ground_truth().hand_door_contact_force, 0.0);
}

/// Arm torques that carry the arm's weight where it is (edan-model's gravity on the robot).
fn carry_weight(w: &mut SimWorld, data: &mut edan_model::Data) {
    let q = w.robot.dynamics.q.clone();
    let g = edan_model::gravity(&w.robot.dynamics.model, data, q.as_slice());
    for k in 0..8 {
        w.arm_tau[k] = g[w.map.arm[k] - 1];
    }
}

/// The hand holding the lever, the fingers closed and settled, the arm's weight carried.
fn holding() -> (SimWorld, edan_model::Data) {
    let mut w = hand_near_lever([-0.012, 0.0, 0.0], 0.0);
    let mut data = edan_model::Data::new(&w.robot.dynamics.model);
    // The arm's brakes released, its weight carried by its motors (as on the running robot).
    let arm = w.map.arm;
    w.robot.set_brakes(&arm, false);
    assert_eq!(close_hand(&mut w), GraspState::Holding);
    for _ in 0..500 {
        carry_weight(&mut w, &mut data);
        w.step();
        assert!(w.grasp_torque.iter().all(|v| v.is_finite()), "the hold's torque is a number");
    }
    assert_eq!(w.grasp, GraspState::Holding);
    let gt = w.ground_truth();
    assert!(gt.chair_contact_force == 0.0 && gt.user_contact_force == 0.0, "the arm should be clear of the chair and the user");
    (w, data)
}

/// A couple `m` (world, N·m) on the hand body, as two opposite forces 5 cm either side of
/// the tcp.
fn couple_on_hand(w: &SimWorld, m: nalgebra::Vector3<f64>) -> Vec<(edan_sim::rapier::prelude::RigidBodyHandle, Vector, Vector)> {
    let hand = w.robot.bodies[w.hand_body];
    let p = w.ee_pose().trans;
    let n = m.norm();
    if n == 0.0 {
        return Vec::new();
    }
    let axis = m / n;
    let a = axis.cross(&if axis.x.abs() < 0.9 { nalgebra::Vector3::x() } else { nalgebra::Vector3::y() }).normalize() * 0.05;
    // 2 a × f = m with f ⟂ a: f = (m × a) / (2 |a|²).
    let f = m.cross(&a) / (2.0 * a.norm_squared());
    let v = |x: nalgebra::Vector3<f64>| Vector::new(x.x, x.y, x.z);
    vec![(hand, v(f), v(p + a)), (hand, v(-f), v(p - a))]
}

fn twist_angle(a: &nalgebra::Matrix3<f64>, b: &nalgebra::Matrix3<f64>) -> f64 {
    nalgebra::Rotation3::from_matrix_unchecked(a * b.transpose()).angle()
}

#[test]
fn a_twist_across_the_lever_beyond_the_breakaway_torque_turns_it_out_of_the_hand() {
    let (mut w, mut data) = holding();
    let g = w.scene.grasp;
    let r0 = w.ee_pose().rot;
    // A growing couple about the vertical, across the horizontal lever: +1 N·m per 200 ms.
    let (mut held_at, mut twist_at) = (0.0, 0.0);
    for k in 0..3000 {
        let m = nalgebra::Vector3::new(0.0, 0.0, 0.005 * k as f64);
        w.external_forces = couple_on_hand(&w, m);
        carry_weight(&mut w, &mut data);
        w.step();
        if w.grasp != GraspState::Holding {
            break;
        }
        held_at = w.grasp_torque.norm();
        twist_at = twist_angle(&w.ee_pose().rot, &r0);
    }
    println!(
        "the hold carried up to {held_at:.2} N·m at {:.1}° of twist, then the lever turned out (breakaway {} N·m, stiffness {} N·m/rad)",
        twist_at.to_degrees(),
        g.breakaway_torque,
        g.rotational_stiffness
    );
    assert_eq!(w.grasp, GraspState::ClosedEmpty, "the lever turns out of the hand");
    assert!(held_at > 0.8 * g.breakaway_torque && held_at <= g.breakaway_torque, "held to {held_at} N·m");
    // The twist at breakaway is the spring's: torque over stiffness, within a fifth (the
    // damping and the hold's force couple carry the rest).
    let expected = g.breakaway_torque / g.rotational_stiffness;
    assert!((twist_at - expected).abs() < 0.2 * expected, "twist {twist_at} rad against {expected} rad");
}

#[test]
fn the_lever_rolls_freely_about_its_own_axis_in_the_closed_hand() {
    let (mut w, mut data) = holding();
    let g = w.scene.grasp;
    let r0 = w.ee_pose().rot;
    let d = w.door.as_ref().unwrap();
    let lever_axis = edan_sim::convert::mat(&w.world.bodies[d.handle].position().rotation).column(0).into_owned();
    // A couple above the breakaway torque about the lever's own axis: the hand rolls on it
    // and keeps it, the hold's torque stays a fraction of the breakaway.
    let mut worst: f64 = 0.0;
    let mut rolled = 0.0;
    for _ in 0..1000 {
        w.external_forces = couple_on_hand(&w, lever_axis * 1.5 * g.breakaway_torque);
        carry_weight(&mut w, &mut data);
        w.step();
        assert_eq!(w.grasp, GraspState::Holding, "the roll should not break the hold");
        worst = worst.max(w.grasp_torque.norm());
        rolled = twist_angle(&w.ee_pose().rot, &r0);
        if rolled > 0.35 {
            break;
        }
    }
    println!("rolled {:.1}° about the lever, the hold's torque at most {worst:.2} N·m", rolled.to_degrees());
    assert!(rolled > 0.35, "the hand should roll on the lever ({rolled} rad)");
    assert!(worst < 0.3 * g.breakaway_torque, "a roll about the lever's axis met {worst} N·m");
}

#[test]
fn a_lever_pressed_into_the_palm_stays_on_it_when_the_fingers_open() {
    // The hand pushes the latched door through its lever with 30 N (what a closer's leaf
    // presses back with at the handle), then the fingers open while it still pushes. The
    // push must carry on through the palm: no force step and no snap at the release, and the
    // palm must not pass into the lever (it used to, until the lever had left the hand's box,
    // and the leaf then met the hand 7 cm later at 70-90 N). The fingers open over their
    // opening time, the hold fading as the palm takes the push.
    let (mut w, mut data) = holding();
    let hand = w.robot.bodies[w.hand_body];
    let push = 30.0;
    let press = |w: &SimWorld| {
        let p = w.ee_pose().trans;
        vec![(hand, Vector::new(push, 0.0, 0.0), Vector::new(p.x, p.y, p.z))]
    };
    for _ in 0..500 {
        w.external_forces = press(&w);
        carry_weight(&mut w, &mut data);
        w.step();
    }
    assert_eq!(w.grasp, GraspState::Holding);
    let held = -w.grasp_force.x; // on the lever (`grasp_force` is the hold's force on the hand)
    let x_held = w.ee_pose().trans.x;
    w.set_hand(false);
    let open_steps = (w.scene.grasp.open_time / w.scene.sim.dt).round() as usize;
    let (mut peak, mut last, mut x_max) = (0.0f64, 0.0, x_held);
    for i in 0..500 {
        w.external_forces = press(&w);
        carry_weight(&mut w, &mut data);
        w.step();
        if i + 1 == open_steps / 2 {
            // Half-way through the fingers' opening: half the push is still the hold's.
            assert_eq!(w.grasp, GraspState::Holding, "the fingers take their opening time");
            let f = -w.grasp_force.x;
            assert!(f > 0.35 * held && f < 0.65 * held, "half-way open, the hold carries {f} N of {held} N");
        }
        let f = w.ground_truth().hand_door_contact_force;
        peak = peak.max(f);
        last = f;
        x_max = x_max.max(w.ee_pose().trans.x);
    }
    println!(
        "held: the hold pushed the lever with {held:.1} N; opened: palm–lever contact {last:.1} N (peak {peak:.1} N), the palm {:.1} mm further in",
        (x_max - x_held) * 1e3
    );
    assert_eq!(w.grasp, GraspState::Open);
    // The hold carried the push (its compression, 6 mm at 5 kN/m), then the palm does.
    assert!((held - push).abs() < 0.1 * push, "the hold carried {held} N of the {push} N push");
    assert!((last - push).abs() < 0.15 * push, "the palm carries {last} N of the {push} N push");
    assert!(peak < 1.5 * push, "the release met the lever with {peak} N");
    assert!(x_max - x_held < 0.005, "the palm went {} m into the lever", x_max - x_held);
}
