//! Physical identities and finite-difference checks of the dynamics and kinematics, on the
//! arm model and on the 17-coordinate whole-body model.

mod common;
use common::*;
use edan_model::*;
use nalgebra::{DMatrix, DVector, Matrix3, Matrix6xX, Vector3};

const N: usize = 200;

fn models() -> Vec<(&'static str, Model)> {
    vec![("arm", arm()), ("whole_body", whole())]
}

fn mass_matrix(model: &Model, data: &mut Data, q: &[f64]) -> DMatrix<f64> {
    crba(model, data, q).clone()
}

#[test]
fn mass_matrix_is_symmetric_positive_definite() {
    for (name, model) in models() {
        let mut data = Data::new(&model);
        let mut rng = Rng::new(1);
        for _ in 0..N {
            let q = rng.config(&model);
            let m = mass_matrix(&model, &mut data, &q);
            assert!((&m - m.transpose()).abs().max() < 1e-12, "{name}: M not symmetric");
            let eig = m.clone().symmetric_eigenvalues();
            assert!(eig.min() > 0.0, "{name}: M not positive definite, min eigenvalue {}", eig.min());
        }
    }
}

#[test]
fn rnea_equals_mass_matrix_times_a_plus_coriolis_plus_gravity() {
    for (name, model) in models() {
        let mut data = Data::new(&model);
        let mut rng = Rng::new(2);
        let n = model.nv();
        for _ in 0..N {
            let (q, v, a) = (rng.config(&model), rng.vector(n, 2.0), rng.vector(n, 5.0));
            let tau = rnea(&model, &mut data, &q, &v, &a).clone();
            compute_all_terms(&model, &mut data, &q, &v);
            let expect = &data.m * DVector::from_column_slice(&a) + &data.c * DVector::from_column_slice(&v) + &data.g;
            let err = (&tau - &expect).amax() / tau.amax().max(1.0);
            assert!(err < 1e-12, "{name}: RNEA vs M a + C v + g differs by {err:e}");
            assert!((&data.nle - (&data.c * DVector::from_column_slice(&v) + &data.g)).amax() < 1e-10);
        }
    }
}

#[test]
fn mdot_minus_two_c_is_skew_and_c_is_the_christoffel_factorization() {
    // Ṁ by central differences along v; C against Christoffel symbols of the first kind from
    // finite differences of M: C_ij = Σ_k ½(∂_k M_ij + ∂_j M_ik − ∂_i M_jk) v_k.
    for (name, model) in models() {
        let mut data = Data::new(&model);
        let mut rng = Rng::new(3);
        let n = model.nv();
        let h = 1e-6;
        for _ in 0..40 {
            let (q, v) = (rng.config(&model), rng.vector(n, 2.0));
            let c = coriolis_matrix(&model, &mut data, &q, &v).clone();
            let mdot = (mass_matrix(&model, &mut data, &axpy(&q, h, &v)) - mass_matrix(&model, &mut data, &axpy(&q, -h, &v))) / (2.0 * h);
            let skew = &mdot - &c * 2.0;
            let scale = c.amax().max(1.0);
            assert!((&skew + skew.transpose()).amax() / scale < 1e-7, "{name}: Ṁ − 2C not skew");
            assert!((&mdot - (&c + c.transpose())).amax() / scale < 1e-7, "{name}: Ṁ ≠ C + Cᵀ");
            let mut dm = Vec::with_capacity(n);
            for k in 0..n {
                let mut e = vec![0.0; n];
                e[k] = 1.0;
                dm.push((mass_matrix(&model, &mut data, &axpy(&q, h, &e)) - mass_matrix(&model, &mut data, &axpy(&q, -h, &e))) / (2.0 * h));
            }
            let mut chris = DMatrix::zeros(n, n);
            for i in 0..n {
                for j in 0..n {
                    chris[(i, j)] = (0..n).map(|k| 0.5 * (dm[k][(i, j)] + dm[j][(i, k)] - dm[i][(j, k)]) * v[k]).sum();
                }
            }
            let err = (&c - &chris).amax() / scale;
            assert!(err < 1e-7, "{name}: C differs from the Christoffel matrix by {err:e}");
        }
    }
}

#[test]
fn gravity_is_the_gradient_of_potential_energy() {
    // g = ∂U/∂q with U = −Σ m_k gᵀ c_k; U from the composite centre of mass.
    for (name, model) in models() {
        let mut data = Data::new(&model);
        let mut rng = Rng::new(4);
        let n = model.nv();
        let potential = |q: &[f64], data: &mut Data| -> f64 {
            forward_kinematics(&model, data, q);
            (1..model.joints.len())
                .map(|i| {
                    let y = model.inertias[i].transformed(&data.o_mi[i]);
                    -model.gravity.dot(&y.h)
                })
                .sum()
        };
        for _ in 0..50 {
            let q = rng.config(&model);
            let g = gravity(&model, &mut data, &q).clone();
            for k in 0..n {
                let mut e = vec![0.0; n];
                e[k] = 1e-6;
                let du = (potential(&axpy(&q, 1.0, &e), &mut data) - potential(&axpy(&q, -1.0, &e), &mut data)) / 2e-6;
                assert!((du - g[k]).abs() < 1e-6 * g.amax().max(1.0), "{name}: g[{k}] = {} but dU/dq = {du}", g[k]);
            }
        }
    }
}

/// Rotation vector of a small rotation: sin θ · axis = vee(R − Rᵀ)/2 (acos-based
/// logarithms lose half the digits near the identity).
fn log3(r: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]) * 0.5
}

#[test]
fn frame_jacobians_match_finite_differences_of_placements() {
    for (name, model) in models() {
        let mut data = Data::new(&model);
        let mut rng = Rng::new(5);
        let n = model.nv();
        let mut j = Matrix6xX::zeros(n);
        let mut dj = Matrix6xX::zeros(n);
        let h = 1e-6;
        for frame in [edan::FRAME_EE, edan::FRAME_ELBOW, edan::FRAME_CAMERA] {
            let fid = model.frame_id(frame).unwrap();
            for _ in 0..50 {
                let (q, v) = (rng.config(&model), rng.vector(n, 1.0));
                let place = |q: &[f64], data: &mut Data| {
                    forward_kinematics(&model, data, q);
                    update_frame_placement(&model, data, fid)
                };
                let (xp, xm) = (place(&axpy(&q, h, &v), &mut data), place(&axpy(&q, -h, &v), &mut data));
                forward_kinematics(&model, &mut data, &q);
                compute_frame_jacobian(&model, &mut data, fid, ReferenceFrame::LocalWorldAligned, &mut j);
                let tw = &j * DVector::from_column_slice(&v);
                let pdot = (xp.trans - xm.trans) / (2.0 * h);
                let w = log3(&(xp.rot * xm.rot.transpose())) / (2.0 * h);
                assert!((pdot - tw.fixed_rows::<3>(0)).norm() < 1e-7, "{name}/{frame}: linear Jacobian");
                assert!((w - tw.fixed_rows::<3>(3)).norm() < 1e-7, "{name}/{frame}: angular Jacobian");
                // J̇ by central differences of J along v, in all three frames.
                for rf in [ReferenceFrame::LocalWorldAligned, ReferenceFrame::Local, ReferenceFrame::World] {
                    let jj = |q: &[f64], data: &mut Data| {
                        forward_kinematics(&model, data, q);
                        let mut out = Matrix6xX::zeros(n);
                        compute_frame_jacobian(&model, data, fid, rf, &mut out);
                        out
                    };
                    let fd = (jj(&axpy(&q, h, &v), &mut data) - jj(&axpy(&q, -h, &v), &mut data)) / (2.0 * h);
                    forward_kinematics_vel(&model, &mut data, &q, &v);
                    compute_frame_jacobian_time_variation(&model, &mut data, fid, rf, &mut dj);
                    assert!(
                        (&fd - &dj).amax() < 1e-6,
                        "{name}/{frame}/{rf:?}: J̇ differs from finite differences by {:e}",
                        (&fd - &dj).amax()
                    );
                }
            }
        }
    }
}
