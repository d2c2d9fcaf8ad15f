//! The per-tick calls allocate nothing once `Data` is built: a counting global allocator
//! over thousands of ticks (copper-rs's habit).

use edan_model::platform::Odometry;
use edan_model::whole_body::{NR, NY, WholeBody, WholeBodyJacobian, whole_body_jacobian};
use edan_model::*;
use nalgebra::{Matrix2, Matrix6xX};

#[global_allocator]
static GLOBAL: edan_test_support::CountingAllocator = edan_test_support::CountingAllocator;

#[test]
fn no_allocation_in_any_per_tick_call() {
    edan_test_support::assert_counter_works();
    edan_test_support::counting(true);
    let arm = Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::arm_options()).unwrap();
    let wb = WholeBody::from_urdf_file(edan::default_urdf_path().unwrap()).unwrap();
    let mut data = Data::new(&arm);
    let mut wd = wb.data();
    let ee = arm.frame_id(edan::FRAME_EE).unwrap();
    let elbow = arm.frame_id(edan::FRAME_ELBOW).unwrap();
    let mut j_ee = Matrix6xX::zeros(8);
    let mut j_elbow = Matrix6xX::zeros(8);
    let mut dj = Matrix6xX::zeros(8);
    let mut jwb = WholeBodyJacobian::zeros();
    let mut odo = Odometry::new(wb.params, [0.0; 3], [0.1, -0.1]);
    let (m_adm, d_adm) = (Matrix2::new(100.0, 0.0, 0.0, 20.0), Matrix2::new(150.0, 0.0, 0.0, 40.0));
    let mut q = [0.0; 8];
    let mut v = [0.0; 8];
    let a = [0.1; 8];
    let mut y = [0.0; NY];
    let mut nu = [0.0; NR];

    let before = edan_test_support::allocations();
    let mut check = 0.0;
    for k in 0..5000 {
        let t = k as f64 * 1e-3;
        for i in 0..8 {
            q[i] = 0.5 * (t + i as f64).sin();
            v[i] = 0.3 * (2.0 * t + i as f64).cos();
        }
        // The per-tick model update of a whole-body controller.
        compute_all_terms(&arm, &mut data, &q, &v);
        compute_frame_jacobian(&arm, &mut data, ee, ReferenceFrame::LocalWorldAligned, &mut j_ee);
        compute_frame_jacobian(&arm, &mut data, elbow, ReferenceFrame::LocalWorldAligned, &mut j_elbow);
        compute_frame_jacobian_time_variation(&arm, &mut data, ee, ReferenceFrame::LocalWorldAligned, &mut dj);
        let tw = frame_velocity(&arm, &mut data, ee, ReferenceFrame::Local);
        whole_body_jacobian(&arm, &mut data, ee, ReferenceFrame::Local, &mut j_ee, &mut jwb);
        // The separate algorithms.
        rnea(&arm, &mut data, &q, &v, &a);
        crba(&arm, &mut data, &q);
        forward_dynamics(&arm, &mut data, &q, &v, &a).unwrap();
        coriolis_matrix(&arm, &mut data, &q, &v);
        gravity(&arm, &mut data, &q);
        nonlinear_effects(&arm, &mut data, &q, &v);
        update_frame_placements(&arm, &mut data);
        // Platform and whole body.
        odo.update(0.3 * t / 0.175, 0.25 * t / 0.175, 1e-3);
        y[9..].copy_from_slice(&q);
        y[..3].copy_from_slice(&odo.xi());
        nu[0] = odo.eta[0];
        nu[1] = odo.eta[1];
        nu[2..].copy_from_slice(&v);
        wb.reduced_dynamics(&mut wd, &y, &nu);
        wb.admittance_shaped(&mut wd, &m_adm, &d_adm);
        check += data.m[(0, 0)] + tw[0] + wd.mbar[(0, 0)] + jwb[(0, 0)];
    }
    let after = edan_test_support::allocations();
    assert!(check.is_finite());
    assert_eq!(after - before, 0, "{} allocations in 5000 ticks", after - before);
}
