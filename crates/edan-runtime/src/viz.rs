//! Foxglove 3D topics of a recording, made on the recorder thread at the viewing rate:
//! `/scene` (`foxglove.SceneUpdate`): the robot's links as the URDF's visual primitives,
//! posed by forward kinematics of the recorded joint angles on the chair's true pose (or the
//! odometry pose without ground truth), the room's walls, and the door leaf at its recorded
//! angle. JSON encoding with a JSON schema, which Foxglove reads as is.

use crate::cdr::GroundTruthMsg;
use crate::record::{RunInfo, TickRecord};
use edan_model::{Data, FrameIndex, Model, Se3, edan, forward_kinematics, update_frame_placement};
use edan_sim::scene::Scene;
use nalgebra::{Matrix3, Rotation3, UnitQuaternion, Vector3};

/// JSON schema of the subset of foxglove.SceneUpdate written.
pub const SCENE_UPDATE_SCHEMA: &str = r#"{"title":"foxglove.SceneUpdate","type":"object","properties":{"deletions":{"type":"array"},"entities":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object"},"frame_id":{"type":"string"},"id":{"type":"string"},"lifetime":{"type":"object"},"frame_locked":{"type":"boolean"},"metadata":{"type":"array"},"arrows":{"type":"array"},"cubes":{"type":"array"},"spheres":{"type":"array"},"cylinders":{"type":"array"},"lines":{"type":"array"},"triangles":{"type":"array"},"texts":{"type":"array"},"models":{"type":"array"}}}}}}"#;

enum Shape {
    Cube([f64; 3]),
    Cylinder(f64, f64),
    Sphere(f64),
}

struct Part {
    frame: FrameIndex,
    origin: Se3,
    shape: Shape,
}

/// What the recorder needs to draw a run.
pub struct Viz {
    model: Option<Model>,
    data: Option<Data>,
    parts: Vec<Part>,
    scene: Option<Scene>,
}

fn pose_json(x: &Se3) -> String {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(x.rot));
    format!(
        r#"{{"position":{{"x":{},"y":{},"z":{}}},"orientation":{{"x":{},"y":{},"z":{},"w":{}}}}}"#,
        x.trans.x, x.trans.y, x.trans.z, q.i, q.j, q.k, q.w
    )
}

fn color(r: f64, g: f64, b: f64, a: f64) -> String {
    format!(r#"{{"r":{r},"g":{g},"b":{b},"a":{a}}}"#)
}

fn rot_z(th: f64) -> Matrix3<f64> {
    *Rotation3::from_axis_angle(&Vector3::z_axis(), th).matrix()
}

impl Viz {
    /// From a run's metadata (scene text and path); draws nothing it cannot build.
    pub fn new(info: &RunInfo) -> Viz {
        let scene = Scene::parse(&info.scene_toml, "recorded scene").ok().map(|mut s| {
            s.dir = std::path::Path::new(&info.scene_path).parent().map(|p| p.to_path_buf()).unwrap_or_default();
            s
        });
        let urdf = scene.as_ref().map(|s| s.urdf_path()).unwrap_or_else(edan::default_urdf_path);
        let model = Model::from_urdf_file_with(&urdf, &edan::arm_options()).ok();
        let mut parts = Vec::new();
        if let (Some(m), Ok(robot)) = (&model, urdf_rs::read_file(&urdf)) {
            for link in &robot.links {
                let Ok(frame) = m.frame_id(&link.name) else { continue };
                for v in &link.visual {
                    let o = Se3::from_xyz_rpy(v.origin.xyz.0, v.origin.rpy.0);
                    let shape = match &v.geometry {
                        urdf_rs::Geometry::Box { size } => Shape::Cube(size.0),
                        urdf_rs::Geometry::Cylinder { radius, length } => Shape::Cylinder(*radius, *length),
                        urdf_rs::Geometry::Sphere { radius } => Shape::Sphere(*radius),
                        _ => continue,
                    };
                    parts.push(Part { frame, origin: o, shape });
                }
            }
        }
        let data = model.as_ref().map(Data::new);
        Viz { model, data, parts, scene }
    }

    /// The `/scene` message for a tick.
    pub fn scene_update(&mut self, t_ns: u64, r: &TickRecord) -> String {
        let (sec, nsec) = (t_ns / 1_000_000_000, t_ns % 1_000_000_000);
        let stamp = format!(r#"{{"sec":{sec},"nsec":{nsec}}}"#);
        let entity = |id: &str, cubes: &[String], cylinders: &[String], spheres: &[String]| {
            format!(
                r#"{{"timestamp":{stamp},"frame_id":"world","id":"{id}","lifetime":{{"sec":0,"nsec":0}},"frame_locked":false,"metadata":[],"arrows":[],"cubes":[{}],"spheres":[{}],"cylinders":[{}],"lines":[],"triangles":[],"texts":[],"models":[]}}"#,
                cubes.join(","),
                spheres.join(","),
                cylinders.join(",")
            )
        };
        let mut entities = Vec::new();
        // The robot on the chair's pose in the floor frame.
        let xi = match &r.truth {
            Some(GroundTruthMsg { chair, .. }) => *chair,
            None => r.state.chair_pose,
        };
        let x_fc = Se3::new(rot_z(xi[2]), Vector3::new(xi[0], xi[1], 0.0));
        if let (Some(m), Some(d)) = (&self.model, self.data.as_mut()) {
            if r.sensor.arm.q.iter().all(|x| x.is_finite()) {
                forward_kinematics(m, d, &r.sensor.arm.q);
                let (mut cubes, mut cyls, mut sph) = (Vec::new(), Vec::new(), Vec::new());
                let grey = color(0.55, 0.6, 0.65, 1.0);
                for p in &self.parts {
                    let x = x_fc.mul(&update_frame_placement(m, d, p.frame)).mul(&p.origin);
                    match p.shape {
                        Shape::Cube(s) => cubes.push(format!(
                            r#"{{"pose":{},"size":{{"x":{},"y":{},"z":{}}},"color":{grey}}}"#,
                            pose_json(&x),
                            s[0],
                            s[1],
                            s[2]
                        )),
                        Shape::Cylinder(rad, len) => cyls.push(format!(
                            r#"{{"pose":{},"size":{{"x":{},"y":{},"z":{len}}},"bottom_scale":1,"top_scale":1,"color":{grey}}}"#,
                            pose_json(&x),
                            2.0 * rad,
                            2.0 * rad
                        )),
                        Shape::Sphere(rad) => sph.push(format!(
                            r#"{{"pose":{},"size":{{"x":{d},"y":{d},"z":{d}}},"color":{grey}}}"#,
                            pose_json(&x),
                            d = 2.0 * rad
                        )),
                    }
                }
                entities.push(entity("robot", &cubes, &cyls, &sph));
            }
        }
        if let Some(sc) = &self.scene {
            let wall = color(0.8, 0.78, 0.72, 0.6);
            let cubes: Vec<String> = sc
                .walls
                .iter()
                .map(|w| {
                    let x = Se3::new(
                        *nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), w.yaw).matrix(),
                        Vector3::new(w.center[0], w.center[1], w.center[2]),
                    );
                    format!(
                        r#"{{"pose":{},"size":{{"x":{},"y":{},"z":{}}},"color":{wall}}}"#,
                        pose_json(&x),
                        w.size[0],
                        w.size[1],
                        w.size[2]
                    )
                })
                .collect();
            entities.push(entity("room", &cubes, &[], &[]));
            if let Some(door) = &sc.door {
                let angle = r.truth.map(|g| g.door_angle).unwrap_or(0.0);
                let a0 = door.along[1].atan2(door.along[0]);
                let th = a0 + door.opening_sign * angle;
                let (c, s) = (th.cos(), th.sin());
                let center = Vector3::new(door.hinge[0] + 0.5 * door.width * c, door.hinge[1] + 0.5 * door.width * s, 0.5 * door.height);
                let x = Se3::new(rot_z(th), center);
                let leaf = format!(
                    r#"{{"pose":{},"size":{{"x":{},"y":{},"z":{}}},"color":{}}}"#,
                    pose_json(&x),
                    door.width,
                    door.thickness,
                    door.height,
                    color(0.6, 0.4, 0.25, 1.0)
                );
                entities.push(entity("door", &[leaf], &[], &[]));
            }
        }
        format!(r#"{{"deletions":[],"entities":[{}]}}"#, entities.join(","))
    }
}
