//! One full control tick of the whole-body controller: odometry, momentum observer,
//! whole-body impedance (model update, Λ, damping design, null space), boundaries,
//! admittance, the safety filter, the velocity PI and the supervisor.
//! `cargo bench -p edan-control --bench tick`.

#[path = "../tests/common/mod.rs"]
mod common;

use criterion::{Criterion, criterion_group, criterion_main};
use edan_control::*;
use edan_model::platform::{Odometry, PlatformParams};
use edan_model::{Model, Se3, edan};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let model = Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::arm_options()).unwrap();
    let ee = model.frame_id(edan::FRAME_EE).unwrap();
    let mut law = WholeBodyImpedance::new(
        &model,
        ImpedanceConfig::paper(800.0, 60.0, 0.8, 80.0, 20.0),
        ee,
        model.frame_id(edan::FRAME_ELBOW).unwrap(),
    );
    let mut obs = MomentumObserver::new(&model, 40.0);
    let mut follow = FollowingMap::new(&model, ee, 0.02);
    let bounds = BoundaryConfig { r_x: 0.8, x_min: 0.1, y_min: -0.6, y_max: 0.4, k_wb: [600.0, 100.0] };
    let mut adm =
        Admittance::new(AdmittanceConfig { m_adm: [60.0, 15.0], d_adm: [150.0, 30.0], eta_max: [0.6, 0.6], rate_max: [0.8, 1.5] });
    let mut safety =
        SafetyFilter::new(SafetyConfig { eta_max: [0.8, 1.0], accel_max: [1.0, 2.0], user_distance_min: 0.3, gamma: 1.2 }).unwrap();
    let mut vel = VelocityController::new(VelocityControlConfig::fixed(PiGains { kp: [2.0, 2.0], ki: [6.0, 6.0] }, [1.2, 1.5], [0.4, 0.6]));
    let mut sup = Supervisor::new(SupervisorConfig { tau_max: [1e3; 8], ..common::packaged().supervisor });
    let mut odo = Odometry::new(PlatformParams::from_model(&model).unwrap(), [0.0; 3], [0.0; 2]);
    let q = [0.0, 0.0, -0.2, 0.0, 1.9, 0.0, 0.8, 0.0];
    let v = [0.05, -0.02, 0.03, 0.0, 0.04, -0.01, 0.02, 0.0];
    let mut target = ImpedanceTarget { x_ee_d: Se3::identity(), p_elbow_d: nalgebra::Vector3::new(0.4, -0.4, 1.1) };
    target.x_ee_d.trans = nalgebra::Vector3::new(0.95, -0.4, 1.0);
    let mut k = 0u64;
    // Which safety path the tick takes: none binds; the velocity limits bind (the filter's
    // closed form); the user-distance barrier binds (the held hand near the user while the
    // chair is asked forward: clarabel's interior point).
    #[derive(Clone, Copy, PartialEq)]
    enum Path {
        Free,
        Limits,
        Barrier,
    }
    let mut tick = |path: Path| {
        k += 1;
        let phi = k as f64 * 1e-3;
        odo.update(phi, 0.98 * phi, 1e-3);
        law.update(&model, &q, &v, &target);
        let r = obs.update(&model, &q, &v, law.out.tau.as_slice(), 1e-3);
        let (tb_follow, _) = follow.platform_wrench(&model, &q, r);
        let p_w = [0.95 - 0.3 + law.out.x_err[0], law.out.x_err[1]];
        let tau_b = platform_wrench(&bounds, p_w[0], p_w[1]);
        let eta_d = adm.update([tau_b[0] + 0.0 * tb_follow[0], tau_b[1]], 1e-3);
        let (request, prev, hand) = match path {
            Path::Free => (eta_d, eta_d, [0.95, -0.4]),
            Path::Limits => ([2.0, 0.0], eta_d, [0.95, -0.4]),
            // Held hand 0.717 m from the user, the chair at 0.5 m/s and asked for 0.6: the
            // barrier allows γ(d − d_min) = 0.5 m/s, inside the rate box, so only it binds.
            Path::Barrier => ([0.6, 0.0], [0.5, 0.0], [0.517, 0.0]),
        };
        let (eta, outcome) = safety.filter(request, prev, hand, [-0.2, 0.0], true, 1e-3);
        // Below the rate box's 0.501: the barrier bound the answer, which only clarabel gives.
        assert!(path != Path::Barrier || (outcome == FilterOutcome::Modified && eta[0] < 0.501 - 2e-4), "{outcome:?} {eta:?}");
        let u = vel.update(eta, odo.eta.into(), 1e-3);
        let mut tau8 = [0.0; 8];
        tau8.copy_from_slice(law.out.tau.as_slice());
        let ok = sup.check(k, &q, &v, &tau8, k, &tau8, &eta);
        black_box((u, ok));
    };
    c.bench_function("control_tick", |b| b.iter(|| tick(Path::Free)));
    c.bench_function("control_tick_velocity_limits_bind", |b| b.iter(|| tick(Path::Limits)));
    c.bench_function("control_tick_user_barrier_binds", |b| b.iter(|| tick(Path::Barrier)));
}

/// The door task's `open` state alone: the arc's update with and without the hinge's
/// refinement (the fit's running sums and the centre's move, each tick the hand holds).
fn task(c: &mut Criterion) {
    use edan_control::task::{Grasp, TaskInput, TaskRun, TaskSpec};
    let text = |refine: &str| {
        let arc = format!(
            r#"{{ kind = "arc", center = {{ frame = "door", at = [0.0, 0.0, 0.0] }}, axis = {{ frame = "door", dir = [0.0, 0.0, 1.0] }}, toward = {{ frame = "door", dir = [0.0, 1.0, 0.0] }}, max_angle = 1.65{refine} }}"#
        );
        common::one_state(&arc, "forward", r#"{ kind = "forward" }"#, "{ progress = 5.0 }")
    };
    let door = common::door();
    let grip = door.grip;
    let chair = Se3::identity();
    for (name, refine) in [
        ("task_update_open_arc", ""),
        ("task_update_open_arc_refined", r#", refine = { along = { frame = "door", dir = [1.0, 0.0, 0.0] }, range = 0.15 }"#),
    ] {
        let mut run = TaskRun::new(TaskSpec::parse(&text(refine), "bench").unwrap(), grip);
        let (mut k, mut p) = (0u64, grip);
        c.bench_function(name, |b| {
            b.iter(|| {
                // The hand follows its target (a held handle); every 10 s the state starts again.
                if k % 10_000 == 0 {
                    run.restart();
                    p = grip;
                }
                let o = run.update(&TaskInput {
                    tick: k,
                    dt: 1e-3,
                    x_fc: &chair,
                    p_hand: black_box(p),
                    axes: [1.0, 0.0, 0.0],
                    grasp: Grasp::Holding,
                    presses: 0,
                    door: Some(&door),
                    f_hand: nalgebra::Vector3::zeros(),
                });
                p = o.target;
                k += 1;
                black_box(o.target)
            })
        });
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench, task
}
criterion_main!(benches);
