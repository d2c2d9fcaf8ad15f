//! URDF → [`Model`], with the validation urdf-rs does not do.
//!
//! urdf-rs parses the XML; this module checks that links and joints form one tree with a
//! single root and no cycles, that every joint names links that exist, that masses and
//! inertias are physical, axes non-zero and limits ordered. Every error names the element.
//! Fixed (and locked) joints are merged: their child's inertia joins the parent body and
//! their child becomes a frame on it.

use crate::error::{ModelError, Result};
use crate::model::{Frame, FrameKind, Joint, JointKind, LoadOptions, Model, RootJoint};
use crate::spatial::{Inertia, Se3};
use nalgebra::{Matrix3, SymmetricEigen, Vector3};
use std::collections::HashMap;
use std::path::Path;

/// Standard gravity, m/s².
pub const STANDARD_GRAVITY: f64 = 9.80665;

impl Model {
    /// Load and validate a URDF file with default options (fixed root, nothing locked).
    pub fn from_urdf_file(path: impl AsRef<Path>) -> Result<Model> {
        Self::from_urdf_file_with(path, &LoadOptions::default())
    }

    /// Load and validate a URDF file.
    pub fn from_urdf_file_with(path: impl AsRef<Path>, opts: &LoadOptions) -> Result<Model> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| ModelError::Io { path: path.display().to_string(), source })?;
        Self::from_urdf_str_with(&text, opts)
    }

    /// Load and validate a URDF document held in a string, with default options.
    pub fn from_urdf_str(text: &str) -> Result<Model> {
        Self::from_urdf_str_with(text, &LoadOptions::default())
    }

    /// Load and validate a URDF document held in a string.
    pub fn from_urdf_str_with(text: &str, opts: &LoadOptions) -> Result<Model> {
        // urdf-rs (through serde-xml-rs) can recurse deeply on hostile input; refuse absurd
        // nesting before handing it over.
        check_nesting(text)?;
        let robot = urdf_rs::read_from_string(text).map_err(|e| ModelError::Parse(e.to_string()))?;
        build(&robot, opts)
    }
}

fn check_nesting(text: &str) -> Result<()> {
    let (mut depth, mut max_depth) = (0i64, 0i64);
    let b = text.as_bytes();
    for i in 0..b.len() {
        if b[i] == b'<' {
            match b.get(i + 1) {
                Some(b'/') => depth -= 1,
                Some(b'?') | Some(b'!') => {}
                _ => {
                    depth += 1;
                    max_depth = max_depth.max(depth);
                }
            }
        } else if b[i] == b'>' && i > 0 && b[i - 1] == b'/' {
            depth -= 1;
        }
    }
    if max_depth > 64 {
        return Err(ModelError::Parse(format!("XML nested {max_depth} levels deep (URDF needs fewer than 10)")));
    }
    Ok(())
}

fn finite3(v: &[f64; 3]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn link_err(link: &str, what: impl Into<String>) -> ModelError {
    ModelError::Link { link: link.into(), what: what.into() }
}

fn joint_err(joint: &str, what: impl Into<String>) -> ModelError {
    ModelError::Joint { joint: joint.into(), what: what.into() }
}

/// Validate a link's inertial element and turn it into an [`Inertia`] in the link frame.
fn link_inertia(link: &urdf_rs::Link) -> Result<Inertia> {
    let inl = &link.inertial;
    let m = inl.mass.value;
    let t = &inl.inertia;
    let vals = [t.ixx, t.ixy, t.ixz, t.iyy, t.iyz, t.izz];
    if !m.is_finite() {
        return Err(link_err(&link.name, format!("mass is {m}, expected a finite value")));
    }
    if m < 0.0 {
        return Err(link_err(&link.name, format!("mass is {m} kg, expected a positive mass")));
    }
    if vals.iter().any(|x| !x.is_finite()) {
        return Err(link_err(&link.name, "inertia has a non-finite entry"));
    }
    if !finite3(&inl.origin.xyz) || !finite3(&inl.origin.rpy) {
        return Err(link_err(&link.name, "inertial origin has a non-finite entry"));
    }
    if m == 0.0 {
        if vals.iter().any(|x| *x != 0.0) {
            return Err(link_err(&link.name, "mass is 0 but the inertia is not: expected a positive mass"));
        }
        return Ok(Inertia::zero());
    }
    let i_local = Matrix3::new(t.ixx, t.ixy, t.ixz, t.ixy, t.iyy, t.iyz, t.ixz, t.iyz, t.izz);
    let eig = SymmetricEigen::new(i_local).eigenvalues;
    let mut p = [eig[0], eig[1], eig[2]];
    p.sort_by(|a, b| a.total_cmp(b));
    let scale = p[2].abs().max(1e-12);
    if p[0] <= 0.0 {
        return Err(link_err(
            &link.name,
            format!("inertia is not positive definite (principal moments {:.3e}, {:.3e}, {:.3e} kg·m²)", p[0], p[1], p[2]),
        ));
    }
    if p[0] + p[1] < p[2] - 1e-9 * scale {
        return Err(link_err(
            &link.name,
            format!(
                "inertia violates the triangle inequality: {:.3e} + {:.3e} < {:.3e} kg·m² (no rigid body has these moments)",
                p[0], p[1], p[2]
            ),
        ));
    }
    let x = Se3::from_xyz_rpy(inl.origin.xyz.0, inl.origin.rpy.0);
    let i_c = x.rot * i_local * x.rot.transpose();
    Ok(Inertia::from_com(m, x.trans, i_c))
}

struct UJoint<'a> {
    j: &'a urdf_rs::Joint,
    movable: bool,
    kind: JointKind,
}

fn build(robot: &urdf_rs::Robot, opts: &LoadOptions) -> Result<Model> {
    if robot.links.is_empty() {
        return Err(ModelError::Tree("the URDF has no links".into()));
    }
    // Links: unique names, valid inertias.
    let mut link_ix: HashMap<&str, usize> = HashMap::new();
    let mut link_inertias = Vec::with_capacity(robot.links.len());
    for (i, l) in robot.links.iter().enumerate() {
        if l.name.is_empty() {
            return Err(ModelError::Tree(format!("link #{i} has an empty name")));
        }
        if link_ix.insert(l.name.as_str(), i).is_some() {
            return Err(link_err(&l.name, "defined twice"));
        }
        link_inertias.push(link_inertia(l)?);
    }
    for name in &opts.lock_joints {
        match robot.joints.iter().find(|j| &j.name == name) {
            None => return Err(joint_err(name, "asked to lock a joint the URDF does not have")),
            Some(j) if j.joint_type == urdf_rs::JointType::Fixed => {
                return Err(joint_err(name, "asked to lock a joint that is already fixed"));
            }
            _ => {}
        }
    }
    // Joints: unique names, links exist, supported types, axes, limits.
    let mut joint_names: HashMap<&str, ()> = HashMap::new();
    let mut parent_of: Vec<Option<usize>> = vec![None; robot.links.len()];
    let mut children: Vec<Vec<usize>> = vec![Vec::new(); robot.links.len()];
    let mut ujoints = Vec::with_capacity(robot.joints.len());
    for (ji, j) in robot.joints.iter().enumerate() {
        if j.name.is_empty() {
            return Err(ModelError::Tree(format!("joint #{ji} has an empty name")));
        }
        if joint_names.insert(j.name.as_str(), ()).is_some() {
            return Err(joint_err(&j.name, "defined twice"));
        }
        let p = *link_ix
            .get(j.parent.link.as_str())
            .ok_or_else(|| joint_err(&j.name, format!("parent link '{}' does not exist", j.parent.link)))?;
        let c = *link_ix
            .get(j.child.link.as_str())
            .ok_or_else(|| joint_err(&j.name, format!("child link '{}' does not exist", j.child.link)))?;
        if p == c {
            return Err(joint_err(&j.name, format!("parent and child are the same link '{}'", j.parent.link)));
        }
        if let Some(prev) = parent_of[c] {
            return Err(joint_err(
                &j.name,
                format!("child link '{}' already has parent joint '{}': a link has one parent", j.child.link, robot.joints[prev].name),
            ));
        }
        parent_of[c] = Some(ji);
        children[p].push(ji);
        if !finite3(&j.origin.xyz) || !finite3(&j.origin.rpy) {
            return Err(joint_err(&j.name, "origin has a non-finite entry"));
        }
        if j.mimic.is_some() {
            return Err(joint_err(&j.name, "mimic joints are not supported"));
        }
        use urdf_rs::JointType as T;
        let locked = opts.lock_joints.iter().any(|n| n == &j.name);
        let (movable, kind) = match j.joint_type {
            T::Fixed => (false, JointKind::Revolute),
            T::Revolute | T::Continuous => (!locked, JointKind::Revolute),
            T::Prismatic => (!locked, JointKind::Prismatic),
            T::Floating | T::Planar | T::Spherical => {
                return Err(joint_err(
                    &j.name,
                    format!("type {:?} is not supported (revolute, continuous, prismatic, fixed)", j.joint_type),
                ));
            }
        };
        if j.joint_type != T::Fixed {
            let a = j.axis.xyz.0;
            if !finite3(&a) {
                return Err(joint_err(&j.name, "axis has a non-finite entry"));
            }
            let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            if n < 1e-9 {
                return Err(joint_err(&j.name, "axis is zero: expected a non-zero direction"));
            }
            let l = &j.limit;
            if matches!(j.joint_type, T::Revolute | T::Prismatic) {
                if l.lower.is_nan() || l.upper.is_nan() {
                    return Err(joint_err(&j.name, "limit lower/upper is NaN"));
                }
                if l.lower > l.upper {
                    return Err(joint_err(&j.name, format!("limit lower {} > upper {}: expected lower ≤ upper", l.lower, l.upper)));
                }
            }
            if l.velocity.is_nan() || l.velocity < 0.0 {
                return Err(joint_err(&j.name, format!("velocity limit {} must be ≥ 0", l.velocity)));
            }
            if l.effort.is_nan() || l.effort < 0.0 {
                return Err(joint_err(&j.name, format!("effort limit {} must be ≥ 0", l.effort)));
            }
        }
        ujoints.push(UJoint { j, movable, kind });
    }
    // One root.
    let roots: Vec<usize> = (0..robot.links.len()).filter(|&i| parent_of[i].is_none()).collect();
    let root = match roots.as_slice() {
        [r] => *r,
        [] => return Err(ModelError::Tree("every link has a parent: the joints form a cycle".into())),
        many => {
            let names: Vec<&str> = many.iter().map(|&i| robot.links[i].name.as_str()).collect();
            return Err(ModelError::Tree(format!("{} root links ({}): expected exactly one", many.len(), names.join(", "))));
        }
    };

    let mut model = Model {
        name: robot.name.clone(),
        joints: vec![Joint {
            name: "universe".into(),
            kind: JointKind::Revolute,
            parent: 0,
            placement: Se3::identity(),
            axis: Vector3::z(),
            lower: f64::NEG_INFINITY,
            upper: f64::INFINITY,
            velocity_limit: f64::INFINITY,
            effort_limit: f64::INFINITY,
        }],
        inertias: vec![Inertia::zero()],
        frames: Vec::new(),
        gravity: Vector3::new(0.0, 0.0, -STANDARD_GRAVITY),
        root_joint: opts.root_joint,
        root_link: robot.links[root].name.clone(),
        collision: Vec::new(),
        collision_skipped: Vec::new(),
    };
    model.frames.push(Frame { name: "universe".into(), kind: FrameKind::Joint, parent: 0, placement: Se3::identity() });
    let mut root_body = 0;
    if opts.root_joint == RootJoint::Planar {
        for (name, kind, axis) in [
            ("root_x", JointKind::Prismatic, Vector3::x()),
            ("root_y", JointKind::Prismatic, Vector3::y()),
            ("root_theta", JointKind::Revolute, Vector3::z()),
        ] {
            let parent = model.joints.len() - 1;
            model.joints.push(Joint {
                name: name.into(),
                kind,
                parent,
                placement: Se3::identity(),
                axis,
                lower: f64::NEG_INFINITY,
                upper: f64::INFINITY,
                velocity_limit: f64::INFINITY,
                effort_limit: f64::INFINITY,
            });
            model.inertias.push(Inertia::zero());
            model.frames.push(Frame {
                name: name.into(),
                kind: FrameKind::Joint,
                parent: model.joints.len() - 1,
                placement: Se3::identity(),
            });
        }
        root_body = model.joints.len() - 1;
    }

    // Depth-first walk from the root link. A movable joint is created when it is popped,
    // so a parent's index is always smaller than its children's.
    enum Item {
        Link { link: usize, body: usize, x_link_in_body: Se3 },
        Movable { ji: usize, parent_body: usize, x_joint_in_body: Se3 },
    }
    let mut visited = vec![false; robot.links.len()];
    let mut stack = vec![Item::Link { link: root, body: root_body, x_link_in_body: Se3::identity() }];
    while let Some(item) = stack.pop() {
        match item {
            Item::Link { link, body, x_link_in_body } => {
                visited[link] = true;
                let li = link_inertias[link].transformed(&x_link_in_body);
                model.inertias[body] = model.inertias[body].add(&li);
                model.frames.push(Frame {
                    name: robot.links[link].name.clone(),
                    kind: FrameKind::Link,
                    parent: body,
                    placement: x_link_in_body,
                });
                // Push children in reverse so that they are visited in URDF order.
                for &ji in children[link].iter().rev() {
                    let j = ujoints[ji].j;
                    let x_joint_in_body = x_link_in_body.mul(&Se3::from_xyz_rpy(j.origin.xyz.0, j.origin.rpy.0));
                    if ujoints[ji].movable {
                        stack.push(Item::Movable { ji, parent_body: body, x_joint_in_body });
                    } else {
                        model.frames.push(Frame { name: j.name.clone(), kind: FrameKind::Joint, parent: body, placement: x_joint_in_body });
                        let child = link_ix[j.child.link.as_str()];
                        stack.push(Item::Link { link: child, body, x_link_in_body: x_joint_in_body });
                    }
                }
            }
            Item::Movable { ji, parent_body, x_joint_in_body } => {
                let uj = &ujoints[ji];
                let j = uj.j;
                let a = j.axis.xyz.0;
                let axis = Vector3::new(a[0], a[1], a[2]).normalize();
                let (lower, upper) = match j.joint_type {
                    urdf_rs::JointType::Continuous => (f64::NEG_INFINITY, f64::INFINITY),
                    _ => (j.limit.lower, j.limit.upper),
                };
                let inf_if_zero = |x: f64| if x > 0.0 { x } else { f64::INFINITY };
                model.joints.push(Joint {
                    name: j.name.clone(),
                    kind: uj.kind,
                    parent: parent_body,
                    placement: x_joint_in_body,
                    axis,
                    lower,
                    upper,
                    velocity_limit: inf_if_zero(j.limit.velocity),
                    effort_limit: inf_if_zero(j.limit.effort),
                });
                model.inertias.push(Inertia::zero());
                let body = model.joints.len() - 1;
                model.frames.push(Frame { name: j.name.clone(), kind: FrameKind::Joint, parent: body, placement: Se3::identity() });
                let child = link_ix[j.child.link.as_str()];
                stack.push(Item::Link { link: child, body, x_link_in_body: Se3::identity() });
            }
        }
    }
    if let Some(i) = visited.iter().position(|v| !v) {
        return Err(ModelError::Tree(format!(
            "link '{}' is not connected to the root '{}' (cycle or separate tree)",
            robot.links[i].name, robot.links[root].name
        )));
    }
    // Every movable joint must move some mass, or M is singular.
    let nb = model.joints.len();
    let mut subtree_mass: Vec<f64> = model.inertias.iter().map(|i| i.mass).collect();
    for i in (1..nb).rev() {
        let p = model.joints[i].parent;
        if p > 0 {
            subtree_mass[p] += subtree_mass[i];
        }
    }
    for i in 1..nb {
        if subtree_mass[i] <= 0.0 {
            return Err(joint_err(
                &model.joints[i].name,
                "moves no mass (every link it carries is massless): the inertia matrix would be singular",
            ));
        }
    }
    let (collision, skipped) = crate::body::collision_volumes(&model, robot);
    model.collision = collision;
    model.collision_skipped = skipped;
    Ok(model)
}
