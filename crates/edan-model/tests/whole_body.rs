//! Eq. (5), Eq. (7) and the reduced dynamics of Eq. (10), Eq. (11), Eq. (12), Eq. (13), Eq. (14), Eq. (15), Eq. (16), Eq. (17), each against an independent path:
//! the 17-coordinate 3D tree, the arm-only model, finite differences and energy balance.

mod common;
use common::*;
use edan_model::whole_body::*;
use edan_model::*;
use nalgebra::{DVector, Matrix2, Matrix6xX, SVector};

fn setup() -> (WholeBody, Model) {
    (WholeBody::from_urdf_file(edan::default_urdf_path().unwrap()).unwrap(), arm())
}

fn random_state(rng: &mut Rng, arm: &Model) -> ([f64; NY], [f64; NR]) {
    let mut y = [0.0; NY];
    for k in 0..9 {
        y[k] = rng.uniform(-3.0, 3.0);
    }
    let qm = rng.config(arm);
    y[9..].copy_from_slice(&qm);
    let mut nu = [0.0; NR];
    for v in nu.iter_mut() {
        *v = rng.uniform(-1.0, 1.0);
    }
    (y, nu)
}

#[test]
fn whole_body_jacobian_equals_the_tree_jacobian_through_s() {
    // Eq. (7) with Ad and J_m of the arm model, against J_tree(y) · S(y) of the 17-dof model.
    let (wb, arm) = setup();
    let mut wd = wb.data();
    let mut ad = Data::new(&arm);
    let mut jm = Matrix6xX::zeros(8);
    let mut jt = Matrix6xX::zeros(NY);
    let mut jwb = WholeBodyJacobian::zeros();
    let mut rng = Rng::new(21);
    let ee_arm = arm.frame_id(edan::FRAME_EE).unwrap();
    let ee_wb = wb.model.frame_id(edan::FRAME_EE).unwrap();
    for _ in 0..200 {
        let (y, nu) = random_state(&mut rng, &arm);
        wb.reduced_dynamics(&mut wd, &y, &nu);
        forward_kinematics(&wb.model, &mut wd.data, &wd.y_tree.clone());
        compute_frame_jacobian(&wb.model, &mut wd.data, ee_wb, ReferenceFrame::Local, &mut jt);
        let via_tree = &jt * &wd.s;
        forward_kinematics(&arm, &mut ad, &y[9..]);
        whole_body_jacobian(&arm, &mut ad, ee_arm, ReferenceFrame::Local, &mut jm, &mut jwb);
        let err = (via_tree - nalgebra::DMatrix::from_column_slice(6, NR, jwb.as_slice())).amax();
        assert!(err < 1e-12, "Eq. (7) Jacobian differs from the tree's by {err:e}");
        // In C's axes (LocalWorldAligned of the arm model) the twist is the same one rotated.
        whole_body_jacobian(&arm, &mut ad, ee_arm, ReferenceFrame::LocalWorldAligned, &mut jm, &mut jwb);
        let nuv = SVector::<f64, NR>::from_column_slice(&nu);
        let tw_c = jwb * nuv;
        whole_body_jacobian(&arm, &mut ad, ee_arm, ReferenceFrame::Local, &mut jm, &mut jwb);
        let tw_e = jwb * nuv;
        let r = ad.o_mf[ee_arm].rot;
        assert!((r * tw_e.fixed_rows::<3>(0) - tw_c.fixed_rows::<3>(0)).norm() < 1e-12);
        assert!((r * tw_e.fixed_rows::<3>(3) - tw_c.fixed_rows::<3>(3)).norm() < 1e-12);
    }
}

#[test]
fn reduced_gravity_and_arm_blocks_match_the_arm_model() {
    let (wb, arm) = setup();
    let mut wd = wb.data();
    let mut ad = Data::new(&arm);
    let mut rng = Rng::new(22);
    for _ in 0..200 {
        let (y, nu) = random_state(&mut rng, &arm);
        wb.reduced_dynamics(&mut wd, &y, &nu);
        // The floor is horizontal: gravity does no work on η (Eq. (17)'s zero block arises).
        assert!(wd.gbar[0].abs() < 1e-9 && wd.gbar[1].abs() < 1e-9, "ḡ_η = {:?}", (wd.gbar[0], wd.gbar[1]));
        let g = gravity(&arm, &mut ad, &y[9..]).clone();
        assert!((wd.gbar.rows(2, 8) - &g).amax() < 1e-10, "ḡ_m ≠ g_m of the arm model");
        let m = crba(&arm, &mut ad, &y[9..]).clone();
        assert!((wd.mbar.view((2, 2), (8, 8)) - &m).amax() < 1e-10, "M̄_mm ≠ M of the arm model");
        assert!((&wd.mbar - wd.mbar.transpose()).amax() < 1e-10);
        assert!(wd.mbar.clone().symmetric_eigenvalues().min() > 0.0, "M̄ not positive definite");
    }
}

#[test]
fn reduced_mbar_dot_equals_cbar_plus_transpose() {
    // d/dt M̄ along the constrained motion, by central differences of y(t) with ẏ = S ν,
    // must equal C̄ + C̄ᵀ (the reduced form keeps the skew-symmetry property).
    let (wb, arm) = setup();
    let mut wd = wb.data();
    let mut rng = Rng::new(23);
    let h = 1e-6;
    for _ in 0..50 {
        let (y, nu) = random_state(&mut rng, &arm);
        wb.reduced_dynamics(&mut wd, &y, &nu);
        let (cbar, s) = (wd.cbar.clone(), wd.s.clone());
        let ydot_paper: Vec<f64> = (0..NY).map(|k| wd.ydot_tree[wb.paper_to_tree[k]]).collect();
        let mut mb = |a: f64| {
            let mut yy = y;
            for k in 0..NY {
                yy[k] += a * ydot_paper[k];
            }
            // M̄ does not depend on ν; keep ν for the selection matrix only.
            wb.reduced_dynamics(&mut wd, &yy, &nu);
            (wd.mbar.clone(), wd.s.clone())
        };
        let ((mp, sp), (mm, sm)) = (mb(h), mb(-h));
        let fd = (mp - mm) / (2.0 * h);
        let err = (&fd - (&cbar + cbar.transpose())).amax() / cbar.amax().max(1.0);
        assert!(err < 1e-6, "dM̄/dt ≠ C̄ + C̄ᵀ ({err:e})");
        wb.reduced_dynamics(&mut wd, &y, &nu);
        let sdot_fd = (sp - sm) / (2.0 * h);
        assert!((&sdot_fd - &wd.sdot).amax() < 1e-6, "Ṡ ≠ dS/dt");
        let _ = s;
    }
}

#[test]
fn unforced_reduced_dynamics_conserve_energy() {
    // M̄ ν̇ = −C̄ ν − ḡ with τ = 0 is the constrained Lagrangian motion: kinetic plus
    // potential energy must stay constant (RK4, 0.25 ms, 1 s).
    let (wb, arm) = setup();
    let mut wd = wb.data();
    let mut rng = Rng::new(24);
    let (mut y, mut nu) = random_state(&mut rng, &arm);
    for v in nu.iter_mut() {
        *v *= 0.5;
    }
    let accel = |wd: &mut WholeBodyData, y: &[f64; NY], nu: &[f64; NR]| -> ([f64; NY], [f64; NR]) {
        wb.reduced_dynamics(wd, y, nu);
        let rhs = -(&wd.cbar * DVector::from_column_slice(nu)) - &wd.gbar;
        let nudot = wd.mbar.clone().cholesky().expect("M̄ SPD").solve(&rhs);
        let mut yd = [0.0; NY];
        for k in 0..NY {
            yd[k] = wd.ydot_tree[wb.paper_to_tree[k]];
        }
        let mut nd = [0.0; NR];
        nd.copy_from_slice(nudot.as_slice());
        (yd, nd)
    };
    let energy = |wd: &mut WholeBodyData, y: &[f64; NY], nu: &[f64; NR]| -> f64 {
        wb.reduced_dynamics(wd, y, nu);
        let n = DVector::from_column_slice(nu);
        let kin = 0.5 * n.dot(&(&wd.mbar * &n));
        let model = &wb.model;
        forward_kinematics(model, &mut wd.data, &wd.y_tree.clone());
        let pot: f64 = (1..model.joints.len()).map(|i| -model.gravity.dot(&model.inertias[i].transformed(&wd.data.o_mi[i]).h)).sum();
        kin + pot
    };
    let e0 = energy(&mut wd, &y, &nu);
    // The casters' short trail (5 cm) makes the motion fast: at 1 ms RK4 drifts by 3 mJ, at
    // 0.5 ms by 0.25 mJ (fourth-order convergence, i.e. integration error, not model error).
    let dt: f64 = 2.5e-4;
    for _ in 0..(1.0 / dt) as usize {
        let (k1y, k1n) = accel(&mut wd, &y, &nu);
        let step = |a: f64, ky: &[f64; NY], kn: &[f64; NR]| {
            let mut yy = y;
            let mut nn = nu;
            for k in 0..NY {
                yy[k] += a * ky[k];
            }
            for k in 0..NR {
                nn[k] += a * kn[k];
            }
            (yy, nn)
        };
        let (y2, n2) = step(0.5 * dt, &k1y, &k1n);
        let (k2y, k2n) = accel(&mut wd, &y2, &n2);
        let (y3, n3) = step(0.5 * dt, &k2y, &k2n);
        let (k3y, k3n) = accel(&mut wd, &y3, &n3);
        let (y4, n4) = step(dt, &k3y, &k3n);
        let (k4y, k4n) = accel(&mut wd, &y4, &n4);
        for k in 0..NY {
            y[k] += dt / 6.0 * (k1y[k] + 2.0 * k2y[k] + 2.0 * k3y[k] + k4y[k]);
        }
        for k in 0..NR {
            nu[k] += dt / 6.0 * (k1n[k] + 2.0 * k2n[k] + 2.0 * k3n[k] + k4n[k]);
        }
    }
    let e1 = energy(&mut wd, &y, &nu);
    let kin0 = {
        let n = DVector::from_column_slice(&nu);
        0.5 * n.dot(&(&wd.mbar * &n))
    };
    assert!((e1 - e0).abs() < 1e-6 * kin0.max(1.0), "energy drifted from {e0} to {e1}");
}

#[test]
fn admittance_shaping_replaces_only_the_platform_rows() {
    let (wb, arm) = setup();
    let mut wd = wb.data();
    let mut rng = Rng::new(25);
    let (y, nu) = random_state(&mut rng, &arm);
    wb.reduced_dynamics(&mut wd, &y, &nu);
    let m_adm = Matrix2::new(120.0, 0.0, 0.0, 30.0);
    let d_adm = Matrix2::new(200.0, 0.0, 0.0, 60.0);
    wb.admittance_shaped(&mut wd, &m_adm, &d_adm);
    assert_eq!(wd.mbar_shaped.view((0, 0), (2, 2)), m_adm);
    assert_eq!(wd.cbar_shaped.view((0, 0), (2, 2)), d_adm);
    assert!(wd.mbar_shaped.view((0, 2), (2, 8)).iter().all(|x| *x == 0.0));
    assert_eq!(wd.mbar_shaped.view((2, 0), (8, 10)), wd.mbar.view((2, 0), (8, 10)));
    assert_eq!(wd.cbar_shaped.view((2, 0), (8, 10)), wd.cbar.view((2, 0), (8, 10)));
    assert_eq!(wd.gbar_shaped[0], 0.0);
    assert_eq!(wd.gbar_shaped.rows(2, 8), wd.gbar.rows(2, 8));
}
