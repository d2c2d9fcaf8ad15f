//! Forward kinematics, frame placements, frame Jacobians and their time derivative.

use crate::data::Data;
use crate::model::{FrameIndex, JointKind, Model};
use crate::spatial::{Se3, ang, lin, motion_cross, skew, stack};
use nalgebra::{Matrix3, Matrix6xX, Vector3, Vector6};

/// In which frame a Jacobian or twist is expressed (Pinocchio's `ReferenceFrame`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ReferenceFrame {
    /// The frame's own axes, at its origin (body twist).
    Local,
    /// World axes, at the world origin (spatial twist).
    World,
    /// World axes, at the frame's origin: the linear rows are the velocity of the frame's
    /// origin in the world.
    LocalWorldAligned,
}

#[inline]
fn joint_rotation(axis: &Vector3<f64>, q: f64) -> Matrix3<f64> {
    let (s, c) = q.sin_cos();
    // Axis-aligned joints (all of EDAN's) get the rotation written out.
    if axis.x == 0.0 && axis.y == 0.0 {
        let s = s * axis.z;
        return Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0);
    }
    if axis.x == 0.0 && axis.z == 0.0 {
        let s = s * axis.y;
        return Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c);
    }
    if axis.y == 0.0 && axis.z == 0.0 {
        let s = s * axis.x;
        return Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c);
    }
    // Rodrigues: R = 1 + sin q â + (1 − cos q) â².
    let k = skew(axis);
    Matrix3::identity() + k * s + k * k * (1.0 - c)
}

/// Joint placements `o_mi` and world motion subspaces `s` at configuration `q`.
pub fn forward_kinematics(model: &Model, data: &mut Data, q: &[f64]) {
    debug_assert_eq!(q.len(), model.nv());
    for i in 1..model.joints.len() {
        let jt = &model.joints[i];
        let qi = q[i - 1];
        let p = &jt.placement;
        data.li_mi[i] = match jt.kind {
            JointKind::Revolute => Se3 { rot: p.rot * joint_rotation(&jt.axis, qi), trans: p.trans },
            JointKind::Prismatic => Se3 { rot: p.rot, trans: p.trans + p.rot * jt.axis * qi },
        };
        let o = if jt.parent == 0 { data.li_mi[i] } else { data.o_mi[jt.parent].mul(&data.li_mi[i]) };
        data.o_mi[i] = o;
        let a = o.rot * jt.axis;
        data.s[i] = match jt.kind {
            JointKind::Revolute => stack(&o.trans.cross(&a), &a),
            JointKind::Prismatic => stack(&a, &Vector3::zeros()),
        };
    }
}

/// [`forward_kinematics`] plus body velocities `ov` and `sdot = v × s`.
pub fn forward_kinematics_vel(model: &Model, data: &mut Data, q: &[f64], v: &[f64]) {
    forward_kinematics(model, data, q);
    debug_assert_eq!(v.len(), model.nv());
    for i in 1..model.joints.len() {
        let p = model.joints[i].parent;
        let vi = data.ov[p] + data.s[i] * v[i - 1]; // ov[0] is the fixed root: always zero
        data.ov[i] = vi;
        data.sdot[i] = motion_cross(&vi, &data.s[i]);
    }
}

/// World pose of frame `fid`, from the joint placements of the last forward kinematics.
#[inline]
pub fn update_frame_placement(model: &Model, data: &mut Data, fid: FrameIndex) -> Se3 {
    let f = &model.frames[fid];
    let x = if f.parent == 0 { f.placement } else { data.o_mi[f.parent].mul(&f.placement) };
    data.o_mf[fid] = x;
    x
}

/// World poses of every frame.
pub fn update_frame_placements(model: &Model, data: &mut Data) {
    for fid in 0..model.frames.len() {
        update_frame_placement(model, data, fid);
    }
}

/// Twist of frame `fid` in the chosen reference frame (after [`forward_kinematics_vel`]).
pub fn frame_velocity(model: &Model, data: &mut Data, fid: FrameIndex, rf: ReferenceFrame) -> Vector6<f64> {
    let x = update_frame_placement(model, data, fid);
    let v0 = data.ov[model.frames[fid].parent];
    let (nu, w) = (lin(&v0), ang(&v0));
    match rf {
        ReferenceFrame::World => v0,
        ReferenceFrame::LocalWorldAligned => stack(&(nu + w.cross(&x.trans)), &w),
        ReferenceFrame::Local => {
            let rt = x.rot.transpose();
            stack(&(rt * (nu + w.cross(&x.trans))), &(rt * w))
        }
    }
}

/// The 6×nv Jacobian of frame `fid` (rows `[linear; angular]`) in reference frame `rf`,
/// written into `j`: `twist = J·v`. Needs [`forward_kinematics`] at the current `q`.
pub fn compute_frame_jacobian(model: &Model, data: &mut Data, fid: FrameIndex, rf: ReferenceFrame, j: &mut Matrix6xX<f64>) {
    debug_assert_eq!(j.ncols(), model.nv());
    let x = update_frame_placement(model, data, fid);
    j.fill(0.0);
    let rt = x.rot.transpose();
    let mut i = model.frames[fid].parent;
    while i > 0 {
        let s = data.s[i];
        let col = match rf {
            ReferenceFrame::World => s,
            ReferenceFrame::LocalWorldAligned => stack(&(lin(&s) + ang(&s).cross(&x.trans)), &ang(&s)),
            ReferenceFrame::Local => stack(&(rt * (lin(&s) + ang(&s).cross(&x.trans))), &(rt * ang(&s))),
        };
        j.set_column(i - 1, &col);
        i = model.joints[i].parent;
    }
}

/// The time derivative `J̇` of [`compute_frame_jacobian`]'s Jacobian, written into `dj`.
/// Needs [`forward_kinematics_vel`] at the current `(q, v)`; `J̇·v` is the velocity-product
/// acceleration of the frame.
pub fn compute_frame_jacobian_time_variation(model: &Model, data: &mut Data, fid: FrameIndex, rf: ReferenceFrame, dj: &mut Matrix6xX<f64>) {
    debug_assert_eq!(dj.ncols(), model.nv());
    let x = update_frame_placement(model, data, fid);
    dj.fill(0.0);
    let parent = model.frames[fid].parent;
    let vp = data.ov[parent];
    let wf = ang(&vp);
    // Velocity of the frame origin.
    let pdot = lin(&vp) + wf.cross(&x.trans);
    let rt = x.rot.transpose();
    let mut i = parent;
    while i > 0 {
        let (s, sd) = (data.s[i], data.sdot[i]);
        let col = match rf {
            ReferenceFrame::World => sd,
            ReferenceFrame::LocalWorldAligned | ReferenceFrame::Local => {
                // d/dt (s_lin + s_ang × p) = ṡ_lin + ṡ_ang × p + s_ang × ṗ
                let jl = lin(&s) + ang(&s).cross(&x.trans);
                let ja = ang(&s);
                let djl = lin(&sd) + ang(&sd).cross(&x.trans) + ja.cross(&pdot);
                let dja = ang(&sd);
                if rf == ReferenceFrame::LocalWorldAligned {
                    stack(&djl, &dja)
                } else {
                    // d/dt (Rᵀ x) = Rᵀ (ẋ − ω × x)
                    stack(&(rt * (djl - wf.cross(&jl))), &(rt * (dja - wf.cross(&ja))))
                }
            }
        };
        dj.set_column(i - 1, &col);
        i = model.joints[i].parent;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};

    #[test]
    fn joint_rotation_matches_nalgebra_for_aligned_and_general_axes() {
        let axes = [
            Vector3::x(),
            -Vector3::x(),
            Vector3::y(),
            -Vector3::y(),
            Vector3::z(),
            -Vector3::z(),
            Vector3::new(0.3, -0.5, 0.8).normalize(),
            Vector3::new(0.0, 0.6, 0.8),
        ];
        for a in axes {
            for q in [-2.5, -0.3, 0.0, 0.7, 3.0] {
                let expect = Rotation3::from_axis_angle(&Unit::new_normalize(a), q);
                assert!((joint_rotation(&a, q) - expect.matrix()).amax() < 1e-15, "axis {a:?}, q {q}");
            }
        }
    }
}
