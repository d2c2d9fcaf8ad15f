//! The control laws allocate nothing per tick (counting global allocator).

mod common;

use edan_control::*;
use edan_model::{Model, edan};

#[global_allocator]
static GLOBAL: edan_test_support::CountingAllocator = edan_test_support::CountingAllocator;

#[test]
fn no_allocation_in_the_control_laws_per_tick() {
    edan_test_support::assert_counter_works();
    edan_test_support::counting(true);
    let model = Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::arm_options()).unwrap();
    let mut law = WholeBodyImpedance::new(
        &model,
        ImpedanceConfig::paper(500.0, 40.0, 0.8, 100.0, 20.0),
        model.frame_id(edan::FRAME_EE).unwrap(),
        model.frame_id(edan::FRAME_ELBOW).unwrap(),
    );
    let target = ImpedanceTarget { x_ee_d: edan_model::Se3::identity(), p_elbow_d: nalgebra::Vector3::new(0.3, -0.4, 1.0) };
    let gains = PiGains { kp: [1.0, 1.0], ki: [2.0, 2.0] };
    let mut vel = VelocityController::new(VelocityControlConfig::fixed(gains, [1.2, 1.5], [0.4, 0.6]));
    let mut adm =
        Admittance::new(AdmittanceConfig { m_adm: [120.0, 30.0], d_adm: [240.0, 45.0], eta_max: [0.6, 0.6], rate_max: [0.8, 1.5] });
    let bounds = BoundaryConfig { r_x: 0.8, x_min: 0.1, y_min: -0.5, y_max: 0.3, k_wb: [200.0, 50.0] };
    let mut obs = MomentumObserver::new(&model, 50.0);
    let mut follow = FollowingMap::new(&model, model.frame_id(edan::FRAME_EE).unwrap(), 0.02);
    let mut safety =
        SafetyFilter::new(SafetyConfig { eta_max: [0.8, 1.0], accel_max: [1.0, 2.0], user_distance_min: 0.3, gamma: 1.2 }).unwrap();
    let mut sup = Supervisor::new(SupervisorConfig { tau_max: [1e3; 8], ..common::packaged().supervisor });
    let mut eta_prev = [0.0; 2];
    let mut q = [0.1, 0.5, 0.2, -1.3, 0.3, 0.9, -0.2, 0.4];
    let v = [0.05; 8];
    let before = edan_test_support::allocations();
    let mut acc = 0.0;
    for k in 0..3000 {
        q[0] = 0.1 + 0.001 * k as f64;
        law.update(&model, &q, &v, &target);
        let r = obs.update(&model, &q, &v, law.out.tau.as_slice(), 1e-3);
        let (tb_follow, _) = follow.platform_wrench(&model, &q, r);
        let tau_b = platform_wrench(&bounds, law.out.x_err[0] + 0.9, law.out.x_err[1]);
        acc += tb_follow[0];
        let eta_d = adm.update(tau_b, 1e-3);
        // (constraints inactive here: the filter's fast path; an active solve is counted below)
        let (eta_safe, _) = safety.filter(eta_d, eta_prev, [0.8, -0.3], [-0.2, 0.0], true, 1e-3);
        eta_prev = eta_safe;
        let mut tau8 = [0.0; 8];
        tau8.copy_from_slice(law.out.tau.as_slice());
        sup.check(k as u64, &q, &v, &tau8, k as u64, &tau8, &eta_safe);
        let u = vel.update(eta_safe, [0.0, 0.0], 1e-3);
        acc += law.out.tau[0] + u[0];
    }
    let after = edan_test_support::allocations();
    assert!(acc.is_finite());
    assert_eq!(after - before, 0, "{} allocations in 3000 ticks", after - before);
    // In the same test: the global counter would see other tests running in parallel.
    active_safety_qp_solves();
}

fn active_safety_qp_solves() {
    let mut safety =
        SafetyFilter::new(SafetyConfig { eta_max: [0.8, 1.0], accel_max: [1.0, 2.0], user_distance_min: 0.3, gamma: 1.2 }).unwrap();
    // Velocity and rate limits active: the closed form (clamp), no solve, no allocation.
    let before = edan_test_support::allocations();
    for _ in 0..100 {
        let (_, o) = safety.filter([3.0, 0.0], [0.0, 0.0], [0.8, -0.3], [-0.2, 0.0], false, 1e-3);
        assert_eq!(o, FilterOutcome::Modified);
    }
    assert_eq!(edan_test_support::allocations() - before, 0, "box-limited commands allocate nothing");
    // The user-distance barrier binding (hand held 0.4 m from the user, chair driving at
    // it): clarabel solves. Known gap: clarabel 0.11's solve() re-creates its timer map
    // (info.reset), one heap allocation per solve. Counted so that a change is noticed.
    safety.filter([0.5, 0.0], [0.12, 0.0], [0.2, 0.0], [-0.2, 0.0], true, 1e-3);
    let before = edan_test_support::allocations();
    for _ in 0..100 {
        let (eta, o) = safety.filter([0.5, 0.0], [0.12, 0.0], [0.2, 0.0], [-0.2, 0.0], true, 1e-3);
        assert_eq!(o, FilterOutcome::Modified);
        assert!((eta[0] - 0.12).abs() < 1e-6, "{eta:?}");
    }
    let n = edan_test_support::allocations() - before;
    assert!(n <= 100, "{n} allocations in 100 barrier-active solves");
}
