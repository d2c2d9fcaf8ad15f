//! The simulator's own per-step computations allocate nothing after warm-up (the robot's
//! dynamics, tyres, contacts, power module, the devices' reads and writes); what a whole step
//! allocates inside Rapier (its step, and the list of modified bodies that every mutable body
//! access appends to and that each step takes away) is measured and reported, not asserted.

use edan_hw::*;
use edan_sim::backend::SimRobot;
use edan_sim::rapier::math::Vector;
use edan_sim::scene::Scene;
use edan_sim::world::SimWorld;

#[global_allocator]
static GLOBAL: edan_test_support::CountingAllocator = edan_test_support::CountingAllocator;

fn count(f: impl FnOnce()) -> usize {
    let a = edan_test_support::allocations();
    f();
    edan_test_support::allocations() - a
}

#[test]
fn a_driving_chair_with_a_moving_arm_allocates_nothing_in_the_simulators_own_code() {
    edan_test_support::assert_counter_works();
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/door.toml");
    let mut sc = Scene::load(p).unwrap();
    sc.camera.enabled = false;
    sc.robot.start = [2.2, 0.25, 0.0]; // the hand reaches the lever: robot–door contacts
    let mut r = SimRobot::new(SimWorld::new(sc).unwrap());
    r.configure().unwrap();
    r.activate().unwrap();
    let volts = r.sim.scene.analog_port.command_to_volts([0.15, 0.05]).0;
    let hand = r.sim.robot.bodies[r.sim.hand_body];
    let map = r.sim.map;
    let dt = r.sim.scene.sim.dt;
    let (mut ours, mut step_world, mut step_rest, mut contact_steps) = (0usize, 0usize, 0usize, 0usize);
    let (warm, n) = (1000, 3000);
    for k in 0..(warm + n) {
        let on = k >= warm;
        edan_test_support::counting(on);
        let mut cmd = ArmCommand::default();
        ours += count(|| {
            let s = r.read_arm().unwrap();
            let _ = r.read_encoders().unwrap();
            for j in 0..8 {
                cmd.tau[j] = 3.0 * ((k as f64) * 0.003 + j as f64).sin() - 2.0 * s.dq[j];
            }
            cmd.tau[1] += 40.0;
            r.write_arm(&cmd).unwrap();
            r.write_analog(&AnalogCommand { stamp: Stamp::default(), volts, inhibit: 0, reserved: [0; 7] }).unwrap();
            let _ = r.sim.ground_truth();
        });
        r.sim.external_forces.clear();
        let pt = r.sim.ee_pose().trans;
        r.sim.external_forces.push((hand, Vector::new(0.0, 0.0, -5.0), Vector::new(pt.x, pt.y, pt.z)));
        // The simulator's own computations, each on the live state (their effect is reset so
        // that the step below is the real one).
        let mut pm = r.sim.power.clone();
        ours += count(|| {
            let _ = pm.update(volts, [r.sim.joint(map.wheels[0]).1, r.sim.joint(map.wheels[1]).1], dt);
        });
        ours += count(|| {
            r.sim.tyres.apply(&mut r.sim.robot, &map, [0.0; 2], dt);
            let who = edan_sim::contact::Parties {
                leaf: None,
                lever: None,
                hand: r.sim.hand_body,
                lever_in_hand: false,
                palm_share: 1.0,
                palm_stiffness: r.sim.scene.grasp.stiffness,
            };
            r.sim.contacts.compute(&r.sim.world, &mut r.sim.robot, who);
            r.sim.robot.reset_forces();
        });
        let saved = (r.sim.robot.dynamics.q.clone(), r.sim.robot.dynamics.v.clone());
        ours += count(|| {
            let _ = r.sim.robot.dynamics.step(dt);
            r.sim.robot.dynamics.q.copy_from(&saved.0);
            r.sim.robot.dynamics.v.copy_from(&saved.1);
        });
        // The real step, in its three parts.
        r.sim.arm_tau = r.applied_tau;
        step_rest += count(|| r.sim.prepare());
        step_world += count(|| r.sim.advance_world());
        step_rest += count(|| r.sim.advance_robot());
        if on && r.sim.contacts.summary.robot_world > 0.0 {
            contact_steps += 1;
        }
    }
    edan_test_support::counting(false);
    println!(
        "{n} steps ({contact_steps} with robot–world contact): edan-sim's own computations {ours} allocations; \
         Rapier's step {step_world} ({:.2}/step); the rest of the step, Rapier's modified-body list {step_rest} ({:.2}/step)",
        step_world as f64 / n as f64,
        step_rest as f64 / n as f64
    );
    assert!(contact_steps > n / 2, "the probe should keep the hand on the lever");
    assert_eq!(ours, 0, "the simulator's own per-step code allocated {ours} times");
}
