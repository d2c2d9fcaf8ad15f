//! The unexpected-contact check against hand wrenches mapped through the arm's own Jacobian
//! (an independent construction of the residual a contact leaves: `r = Jᵀ w`).

use edan_control::{ContactConfig, ContactMonitor, ControlConfig};
use edan_model::{Data, Model, ReferenceFrame, compute_frame_jacobian, edan, forward_kinematics};
use nalgebra::{Matrix6xX, Vector6};

fn arm() -> (Model, [f64; 8], Matrix6xX<f64>, [[f64; 2]; 8]) {
    let model = Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::arm_options()).unwrap();
    let q = [0.1, -0.4, 0.2, 1.2, 0.3, -0.5, 0.4, 0.2];
    let mut data = Data::new(&model);
    forward_kinematics(&model, &mut data, &q);
    let ee = model.frame_id(edan::FRAME_EE).unwrap();
    let mut j = Matrix6xX::zeros(model.nv());
    compute_frame_jacobian(&model, &mut data, ee, ReferenceFrame::LocalWorldAligned, &mut j);
    let (lo, hi) = (model.lower_limits(), model.upper_limits());
    let limits = std::array::from_fn(|k| [lo[k], hi[k]]);
    (model, q, j, limits)
}

fn residual(j: &Matrix6xX<f64>, w: &Vector6<f64>) -> Vec<f64> {
    (j.transpose() * w).iter().copied().collect()
}

#[test]
fn a_hand_force_within_the_bound_never_trips_and_one_beyond_it_trips_after_its_persistence() {
    let (_, q, j, limits) = arm();
    let cfg = ContactConfig::default();
    let mut mon = ContactMonitor::new(cfg, limits);
    for dir in [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.6, -0.6, 0.53]] {
        let d = nalgebra::Vector3::from(dir).normalize();
        // At the bound, in any direction, plus a moment within its bound: explained.
        let w = Vector6::new(d.x, d.y, d.z, 0.0, 0.0, 0.0) * cfg.force;
        let mut w_m = w;
        w_m[5] = 0.9 * cfg.force * cfg.moment_arm;
        for w in [w, w_m] {
            for _ in 0..10 {
                assert!(!mon.check(&q, &residual(&j, &w), &j, cfg.force).tripped(), "{dir:?}: within the bound");
            }
        }
        // Twice the bound: tripped on the persist_ticks-th tick, not before.
        mon.reset();
        let r = residual(&j, &(w * 2.0));
        for k in 1..=cfg.persist_ticks {
            let c = mon.check(&q, &r, &j, cfg.force);
            assert_eq!(c.tripped(), k == cfg.persist_ticks, "{dir:?}: tick {k}");
            // (`c.force`, the fit's size, is shrunk by the ridge along directions that move
            // little joint torque; the trip does not depend on it.)
        }
        mon.reset();
        // A larger bound (a task state that pushes) explains it.
        for _ in 0..10 {
            assert!(!mon.check(&q, &r, &j, 2.0 * cfg.force + 1.0).tripped());
        }
    }
}

#[test]
fn friction_below_the_floor_and_a_joint_on_its_limit_are_not_contacts() {
    let (_, q, j, limits) = arm();
    let cfg = ContactConfig::default();
    let mut mon = ContactMonitor::new(cfg, limits);
    let friction: Vec<f64> = cfg.torque_floor.iter().enumerate().map(|(k, f)| if k % 2 == 0 { 0.95 * f } else { -0.95 * f }).collect();
    for _ in 0..10 {
        assert!(!mon.check(&q, &friction, &j, cfg.force).tripped());
    }
    // 30 N·m on joint 3 alone, no hand wrench explains it: a contact on the arm...
    let mut r = vec![0.0; 8];
    r[3] = 30.0;
    let hits = (0..5).filter(|_| mon.check(&q, &r, &j, cfg.force).tripped()).count();
    assert!(hits > 0, "a torque no bounded hand wrench explains is a contact");
    // ...unless joint 3 is on its limit: the stop's torque.
    mon.reset();
    let mut q_lim = q;
    q_lim[3] = limits[3][1] - 0.5 * cfg.limit_zone;
    for _ in 0..10 {
        assert!(!mon.check(&q_lim, &r, &j, cfg.force).tripped(), "a limit's torque is the stop's");
    }
    // The retreat yields to the push: positive work of the residual along it.
    let d = mon.retreat_direction(&q, &r);
    assert!(d.iter().zip(&r).map(|(a, b)| a * b).sum::<f64>() > 0.0);
    assert!(mon.retreat_direction(&q_lim, &r).iter().all(|x| *x == 0.0));
}

#[test]
fn a_contact_configuration_out_of_range_is_refused_naming_its_key() {
    let text = std::fs::read_to_string(edan_model::edan::default_urdf_path().unwrap().parent().unwrap().join("edan.toml")).unwrap();
    let table: toml::Table = toml::from_str(&text).unwrap();
    let control = table["control"].clone();
    let cfg: ControlConfig = control.clone().try_into().unwrap();
    cfg.validate().unwrap();
    for (key, bad) in [("force", -1.0), ("observer_gain", 5000.0), ("retreat", f64::NAN)] {
        let mut c = cfg;
        match key {
            "force" => c.contact.force = bad,
            "observer_gain" => c.contact.observer_gain = bad,
            _ => c.contact.retreat = bad,
        }
        let e = c.validate().unwrap_err();
        assert_eq!(e.key, format!("contact.{key}"), "{e}");
    }
}

/// The chair's check on synthetic wheel speeds: a chair slowing on both wheels while its
/// command holds is held; one converging down to its command, one lagging a command that
/// grows, and one with a single wheel stopping (a stuck encoder) are not.
#[test]
fn the_chair_check_tells_a_held_chair_from_ramps_and_a_stuck_encoder() {
    let (_, _, _, limits) = arm();
    let cfg = ContactConfig::default();
    let dt = 1e-3;
    // Run `n` ticks of rim speeds and command as functions of the tick; true if it tripped.
    let run = |f: &dyn Fn(f64) -> ([f64; 2], f64)| {
        let mut mon = ContactMonitor::new(cfg, limits);
        (0..400).any(|k| {
            let (rims, cmd) = f(k as f64 * dt);
            mon.check_chair(rims, cmd, dt)
        })
    };
    let slow = |t: f64| (0.3 - 1.5 * (t - 0.1).max(0.0)).max(0.0);
    // Held: the command stays at 0.3 m/s, both wheels slow at 1.5 m/s² from t = 0.1 s.
    assert!(run(&|t| ([slow(t), slow(t)], 0.3)), "a held chair");
    // Converging: the chair at 0.4 m/s slows at 1.5 m/s² to its 0.3 m/s command.
    let conv = |t: f64| (0.4 - 1.5 * t).max(0.3);
    assert!(!run(&|t| ([conv(t), conv(t)], 0.3)), "a chair slowing to its command");
    // Lagging: the command grows at 1 m/s², the chair at a constant 0.3 m/s.
    assert!(!run(&|t| ([0.3, 0.3], 0.3 + t)), "a chair behind a growing command");
    // A stuck encoder: one wheel's speed falls to zero, the other keeps the command.
    assert!(!run(&|t| ([slow(t), 0.3], 0.3)), "one wheel alone");
    // Reversing: the same held case backward.
    assert!(run(&|t| ([-slow(t), -slow(t)], -0.3)), "a chair held while reversing");
}

#[test]
fn the_sensed_hand_force_points_along_the_push_and_never_trips() {
    // What an ended task's hand yields to: the fit of a pure hand force, in its direction.
    let (_, q, j, limits) = arm();
    let cfg = ContactConfig::default();
    let mut mon = ContactMonitor::new(cfg, limits);
    for dir in [[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [0.6, -0.6, 0.53]] {
        let d = nalgebra::Vector3::from(dir).normalize();
        // Three times the bound, long past the persistence: sensed, not judged.
        let w = Vector6::new(d.x, d.y, d.z, 0.0, 0.0, 0.0) * (3.0 * cfg.force);
        for _ in 0..(2 * cfg.persist_ticks) {
            let c = mon.sense(&q, &residual(&j, &w), &j, cfg.force);
            assert!(!c.tripped() && c.ticks == 0);
            let f = nalgebra::Vector3::from(c.hand_force);
            assert!(f.normalize().dot(&d) > 0.95, "{dir:?}: sensed along {f:?}");
            assert!((f.norm() / (3.0 * cfg.force) - 1.0).abs() < 0.3, "{dir:?}: {} N of {} N", f.norm(), 3.0 * cfg.force);
        }
        // The check itself reports the same force.
        let c = mon.check(&q, &residual(&j, &w), &j, cfg.force);
        assert!(nalgebra::Vector3::from(c.hand_force).normalize().dot(&d) > 0.95);
        mon.reset();
    }
    // Within the floors: nothing sensed.
    let c = mon.sense(&q, &[0.1; 8], &j, cfg.force);
    assert_eq!(c.hand_force, [0.0; 3]);
}
