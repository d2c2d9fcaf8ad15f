//! criterion benchmarks of each algorithm on the 8-axis arm and of the per-tick model update
//! a whole-body controller needs (FK + end-effector and elbow Jacobians + M + C + g).
//! `cargo bench -p edan-model --bench model`; the Pinocchio side is
//! `scripts/bench_pinocchio.sh`, and BENCHMARKS.md holds both.

use criterion::{Criterion, criterion_group, criterion_main};
use edan_model::whole_body::{NR, NY, WholeBody};
use edan_model::*;
use nalgebra::Matrix6xX;
use std::hint::black_box;

fn config() -> ([f64; 8], [f64; 8], [f64; 8]) {
    let q = [0.3, -0.5, 0.7, 1.1, -0.4, 0.9, -0.2, 0.6];
    let v = [0.2, -0.1, 0.4, 0.3, -0.5, 0.1, 0.6, -0.3];
    let a = [1.0, -0.5, 0.3, 0.2, -0.4, 0.8, -0.6, 0.1];
    (q, v, a)
}

fn bench(c: &mut Criterion) {
    let arm = Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::arm_options()).unwrap();
    let mut d = Data::new(&arm);
    let (q, v, a) = config();
    let ee = arm.frame_id(edan::FRAME_EE).unwrap();
    let elbow = arm.frame_id(edan::FRAME_ELBOW).unwrap();
    let mut j1 = Matrix6xX::zeros(8);
    let mut j2 = Matrix6xX::zeros(8);

    c.bench_function("fk", |b| b.iter(|| forward_kinematics(&arm, &mut d, black_box(&q))));
    forward_kinematics(&arm, &mut d, &q);
    c.bench_function("two_frame_jacobians", |b| {
        b.iter(|| {
            forward_kinematics(&arm, &mut d, black_box(&q));
            compute_frame_jacobian(&arm, &mut d, ee, ReferenceFrame::LocalWorldAligned, &mut j1);
            compute_frame_jacobian(&arm, &mut d, elbow, ReferenceFrame::LocalWorldAligned, &mut j2);
        })
    });
    c.bench_function("crba", |b| {
        b.iter(|| {
            crba(&arm, &mut d, black_box(&q));
        })
    });
    c.bench_function("gravity", |b| {
        b.iter(|| {
            gravity(&arm, &mut d, black_box(&q));
        })
    });
    c.bench_function("coriolis_matrix", |b| {
        b.iter(|| {
            coriolis_matrix(&arm, &mut d, black_box(&q), black_box(&v));
        })
    });
    c.bench_function("rnea", |b| {
        b.iter(|| {
            rnea(&arm, &mut d, black_box(&q), black_box(&v), black_box(&a));
        })
    });
    c.bench_function("nonlinear_effects", |b| {
        b.iter(|| {
            nonlinear_effects(&arm, &mut d, black_box(&q), black_box(&v));
        })
    });
    c.bench_function("frame_jacobian_time_variation", |b| {
        forward_kinematics_vel(&arm, &mut d, &q, &v);
        b.iter(|| compute_frame_jacobian_time_variation(&arm, &mut d, ee, ReferenceFrame::LocalWorldAligned, &mut j1))
    });
    // The per-tick update: one shared forward sweep, then M, C, g and the two Jacobians.
    c.bench_function("tick_update", |b| {
        b.iter(|| {
            compute_all_terms(&arm, &mut d, black_box(&q), black_box(&v));
            compute_frame_jacobian(&arm, &mut d, ee, ReferenceFrame::LocalWorldAligned, &mut j1);
            compute_frame_jacobian(&arm, &mut d, elbow, ReferenceFrame::LocalWorldAligned, &mut j2);
        })
    });
    // The same work as separate calls (what the Pinocchio column sums).
    c.bench_function("tick_update_separate_calls", |b| {
        b.iter(|| {
            forward_kinematics(&arm, &mut d, black_box(&q));
            compute_frame_jacobian(&arm, &mut d, ee, ReferenceFrame::LocalWorldAligned, &mut j1);
            compute_frame_jacobian(&arm, &mut d, elbow, ReferenceFrame::LocalWorldAligned, &mut j2);
            crba(&arm, &mut d, black_box(&q));
            coriolis_matrix(&arm, &mut d, black_box(&q), black_box(&v));
            gravity(&arm, &mut d, black_box(&q));
        })
    });
    let wb = WholeBody::from_urdf_file(edan::default_urdf_path().unwrap()).unwrap();
    let mut wd = wb.data();
    let mut y = [0.1; NY];
    y[9..].copy_from_slice(&q);
    let mut nu = [0.2; NR];
    nu[2..].copy_from_slice(&v);
    c.bench_function("reduced_dynamics_17dof", |b| b.iter(|| wb.reduced_dynamics(&mut wd, black_box(&y), black_box(&nu))));
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(2));
    targets = bench
}
criterion_main!(benches);
