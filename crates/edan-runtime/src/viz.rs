//! Foxglove 3D topics of a recording, made on the recorder thread at the viewing rate:
//! `/scene` (`foxglove.SceneUpdate`): the robot's links as the URDF's visual primitives,
//! posed by forward kinematics of the recorded joint angles on the chair's true pose (or the
//! odometry pose without ground truth), and whatever the caller's [`WorldView`] draws of
//! the world around it (the simulator's room and door). Built as [`Entity`]s and [`Tf`]s,
//! then encoded as JSON with a JSON schema (the default recording, which Foxglove reads as
//! is) or as CDR `foxglove_msgs`/`tf2_msgs` (a ROS 2 recording, [`crate::ros2`]).

use crate::record::{RunInfo, TickRecord};
use edan_model::{Data, FrameIndex, Model, Se3, edan, forward_kinematics, update_frame_placement};
use nalgebra::{Rotation3, UnitQuaternion};

/// The frame every `/scene` entity is in.
pub const WORLD_FRAME: &str = "world";

/// What the recorder draws of the world beyond the robot (a simulated backend knows its
/// scene; a hardware backend may know a map). Runs on the recorder thread.
pub trait WorldView: Send {
    /// Append the world's entities at this tick (in [`WORLD_FRAME`]).
    fn entities(&mut self, r: &TickRecord, out: &mut Vec<Entity>);
}

/// A solid primitive of an [`Entity`]: a box (`size` its edges), a cylinder along its z
/// (`size`: the diameters along x and y, the length) or a sphere (`size`: its diameters).
#[derive(Clone, Copy, Debug)]
pub struct Solid {
    /// Its centre and orientation in [`WORLD_FRAME`].
    pub pose: Se3,
    /// Its size (m).
    pub size: [f64; 3],
    /// RGBA in 0..1.
    pub color: [f64; 4],
}

/// One `SceneEntity`: the robot, the room, the door.
#[derive(Clone, Debug, Default)]
pub struct Entity {
    /// Its id (an update replaces the entity of the same id).
    pub id: String,
    /// Boxes.
    pub cubes: Vec<Solid>,
    /// Cylinders.
    pub cylinders: Vec<Solid>,
    /// Spheres.
    pub spheres: Vec<Solid>,
}

/// One transform of `/tf`: `child` in `parent`, translation `p` and unit quaternion `q`
/// (x, y, z, w).
#[derive(Clone, Copy, Debug)]
pub struct Tf {
    /// Parent frame.
    pub parent: &'static str,
    /// Child frame.
    pub child: &'static str,
    /// Translation (m).
    pub p: [f64; 3],
    /// Rotation.
    pub q: [f64; 4],
}

/// JSON schemas of the Foxglove message types written, every field typed (Foxglove's plot
/// and raw-message panels read the field types from the schema).
pub mod schema {
    fn obj(title: &str, props: &[(&str, String)]) -> String {
        let p: Vec<String> = props.iter().map(|(k, v)| format!("\"{k}\":{v}")).collect();
        let title = if title.is_empty() { String::new() } else { format!("\"title\":\"{title}\",") };
        format!("{{{title}\"type\":\"object\",\"properties\":{{{}}}}}", p.join(","))
    }
    fn arr(items: String) -> String {
        format!("{{\"type\":\"array\",\"items\":{items}}}")
    }
    fn num() -> String {
        r#"{"type":"number"}"#.into()
    }
    fn string() -> String {
        r#"{"type":"string"}"#.into()
    }
    fn boolean() -> String {
        r#"{"type":"boolean"}"#.into()
    }
    fn uint() -> String {
        r#"{"type":"integer","minimum":0}"#.into()
    }
    fn enumeration(title: &str, values: &[&str]) -> String {
        let v: Vec<String> = values.iter().enumerate().map(|(i, n)| format!(r#"{{"title":"{n}","const":{i}}}"#)).collect();
        format!(r#"{{"title":"{title}","type":"integer","oneOf":[{}]}}"#, v.join(","))
    }
    fn time(title: &str) -> String {
        obj(title, &[("sec", r#"{"type":"integer"}"#.into()), ("nsec", r#"{"type":"integer","minimum":0,"maximum":999999999}"#.into())])
    }
    fn xyz(title: &str) -> String {
        obj(title, &[("x", num()), ("y", num()), ("z", num())])
    }
    fn quaternion() -> String {
        obj("foxglove.Quaternion", &[("x", num()), ("y", num()), ("z", num()), ("w", num())])
    }
    fn pose() -> String {
        obj("foxglove.Pose", &[("position", xyz("foxglove.Vector3")), ("orientation", quaternion())])
    }
    fn color() -> String {
        obj("foxglove.Color", &[("r", num()), ("g", num()), ("b", num()), ("a", num())])
    }

    /// `foxglove.FrameTransforms`.
    pub fn frame_transforms() -> String {
        let t = obj(
            "foxglove.FrameTransform",
            &[
                ("timestamp", time("time")),
                ("parent_frame_id", string()),
                ("child_frame_id", string()),
                ("translation", xyz("foxglove.Vector3")),
                ("rotation", quaternion()),
            ],
        );
        obj("foxglove.FrameTransforms", &[("transforms", arr(t))])
    }

    /// `foxglove.SceneUpdate`, with `SceneEntity` and all its primitives.
    pub fn scene_update() -> String {
        let sized = |title: &str| obj(title, &[("pose", pose()), ("size", xyz("foxglove.Vector3")), ("color", color())]);
        let arrow = obj(
            "foxglove.ArrowPrimitive",
            &[
                ("pose", pose()),
                ("shaft_length", num()),
                ("shaft_diameter", num()),
                ("head_length", num()),
                ("head_diameter", num()),
                ("color", color()),
            ],
        );
        let cylinder = obj(
            "foxglove.CylinderPrimitive",
            &[("pose", pose()), ("size", xyz("foxglove.Vector3")), ("bottom_scale", num()), ("top_scale", num()), ("color", color())],
        );
        let line = obj(
            "foxglove.LinePrimitive",
            &[
                ("type", enumeration("foxglove.LineType", &["LINE_STRIP", "LINE_LOOP", "LINE_LIST"])),
                ("pose", pose()),
                ("thickness", num()),
                ("scale_invariant", boolean()),
                ("points", arr(xyz("foxglove.Point3"))),
                ("color", color()),
                ("colors", arr(color())),
                ("indices", arr(uint())),
            ],
        );
        let triangles = obj(
            "foxglove.TriangleListPrimitive",
            &[
                ("pose", pose()),
                ("points", arr(xyz("foxglove.Point3"))),
                ("color", color()),
                ("colors", arr(color())),
                ("indices", arr(uint())),
            ],
        );
        let text = obj(
            "foxglove.TextPrimitive",
            &[
                ("pose", pose()),
                ("billboard", boolean()),
                ("font_size", num()),
                ("scale_invariant", boolean()),
                ("color", color()),
                ("text", string()),
            ],
        );
        let model = obj(
            "foxglove.ModelPrimitive",
            &[
                ("pose", pose()),
                ("scale", xyz("foxglove.Vector3")),
                ("color", color()),
                ("override_color", boolean()),
                ("url", string()),
                ("media_type", string()),
                ("data", r#"{"type":"string","contentEncoding":"base64"}"#.into()),
            ],
        );
        let entity = obj(
            "foxglove.SceneEntity",
            &[
                ("timestamp", time("time")),
                ("frame_id", string()),
                ("id", string()),
                ("lifetime", time("duration")),
                ("frame_locked", boolean()),
                ("metadata", arr(obj("foxglove.KeyValuePair", &[("key", string()), ("value", string())]))),
                ("arrows", arr(arrow)),
                ("cubes", arr(sized("foxglove.CubePrimitive"))),
                ("spheres", arr(sized("foxglove.SpherePrimitive"))),
                ("cylinders", arr(cylinder)),
                ("lines", arr(line)),
                ("triangles", arr(triangles)),
                ("texts", arr(text)),
                ("models", arr(model)),
            ],
        );
        let deletion = obj(
            "foxglove.SceneEntityDeletion",
            &[
                ("timestamp", time("time")),
                ("type", enumeration("foxglove.SceneEntityDeletionType", &["MATCHING_ID", "ALL"])),
                ("id", string()),
            ],
        );
        obj("foxglove.SceneUpdate", &[("deletions", arr(deletion)), ("entities", arr(entity))])
    }
}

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
    world: Option<Box<dyn WorldView>>,
}

fn stamp_json(t_ns: u64) -> String {
    format!(r#"{{"sec":{},"nsec":{}}}"#, t_ns / 1_000_000_000, t_ns % 1_000_000_000)
}

fn pose_json(x: &Se3) -> String {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(x.rot));
    format!(
        r#"{{"position":{{"x":{},"y":{},"z":{}}},"orientation":{{"x":{},"y":{},"z":{},"w":{}}}}}"#,
        x.trans.x, x.trans.y, x.trans.z, q.i, q.j, q.k, q.w
    )
}

fn solid_json(s: &Solid, extra: &str) -> String {
    let c = s.color;
    format!(
        r#"{{"pose":{},"size":{{"x":{},"y":{},"z":{}}},{extra}"color":{{"r":{},"g":{},"b":{},"a":{}}}}}"#,
        pose_json(&s.pose),
        s.size[0],
        s.size[1],
        s.size[2],
        c[0],
        c[1],
        c[2],
        c[3]
    )
}

/// `/scene` as Foxglove JSON (`foxglove.SceneUpdate`, [`schema::scene_update`]).
pub fn scene_json(t_ns: u64, entities: &[Entity]) -> String {
    let stamp = stamp_json(t_ns);
    let e: Vec<String> = entities
        .iter()
        .map(|e| {
            let list = |v: &[Solid], extra: &str| v.iter().map(|s| solid_json(s, extra)).collect::<Vec<_>>().join(",");
            format!(
                r#"{{"timestamp":{stamp},"frame_id":"{WORLD_FRAME}","id":"{}","lifetime":{{"sec":0,"nsec":0}},"frame_locked":false,"metadata":[],"arrows":[],"cubes":[{}],"spheres":[{}],"cylinders":[{}],"lines":[],"triangles":[],"texts":[],"models":[]}}"#,
                e.id,
                list(&e.cubes, ""),
                list(&e.spheres, ""),
                list(&e.cylinders, r#""bottom_scale":1,"top_scale":1,"#)
            )
        })
        .collect();
    format!(r#"{{"deletions":[],"entities":[{}]}}"#, e.join(","))
}

/// `/tf` as Foxglove JSON (`foxglove.FrameTransforms`, [`schema::frame_transforms`]).
pub fn tf_json(t_ns: u64, tfs: &[Tf]) -> String {
    let stamp = stamp_json(t_ns);
    let v: Vec<String> = tfs
        .iter()
        .map(|t| {
            format!(
                r#"{{"timestamp":{stamp},"parent_frame_id":"{}","child_frame_id":"{}","translation":{{"x":{},"y":{},"z":{}}},"rotation":{{"x":{},"y":{},"z":{},"w":{}}}}}"#,
                t.parent, t.child, t.p[0], t.p[1], t.p[2], t.q[0], t.q[1], t.q[2], t.q[3]
            )
        })
        .collect();
    format!(r#"{{"transforms":[{}]}}"#, v.join(","))
}

impl Viz {
    /// From a run's metadata (the recorded URDF) and the caller's view of the world;
    /// draws nothing it cannot build.
    pub fn new(info: &RunInfo, world: Option<Box<dyn WorldView>>) -> Viz {
        let robot = if info.urdf.is_empty() { None } else { urdf_rs::read_from_string(&info.urdf).ok() };
        let model = robot.as_ref().and_then(|_| Model::from_urdf_str_with(&info.urdf, &edan::arm_options()).ok());
        let mut parts = Vec::new();
        if let (Some(m), Some(robot)) = (&model, &robot) {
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
        Viz { model, data, parts, world }
    }

    /// The entities of `/scene` at a tick, into `out` (cleared).
    pub fn scene(&mut self, r: &TickRecord, out: &mut Vec<Entity>) {
        out.clear();
        // The robot on the chair's pose in the floor frame.
        let xi = match &r.truth {
            Some(g) => g.chair,
            None => r.state.chair_pose,
        };
        let x_fc = Se3::planar(xi);
        if let (Some(m), Some(d)) = (&self.model, self.data.as_mut()) {
            if r.sensor.arm.q.iter().all(|x| x.is_finite()) {
                forward_kinematics(m, d, &r.sensor.arm.q);
                let mut robot = Entity { id: "robot".into(), ..Default::default() };
                let grey = [0.55, 0.6, 0.65, 1.0];
                for p in &self.parts {
                    let pose = x_fc.mul(&update_frame_placement(m, d, p.frame)).mul(&p.origin);
                    match p.shape {
                        Shape::Cube(size) => robot.cubes.push(Solid { pose, size, color: grey }),
                        Shape::Cylinder(rad, len) => robot.cylinders.push(Solid { pose, size: [2.0 * rad, 2.0 * rad, len], color: grey }),
                        Shape::Sphere(rad) => robot.spheres.push(Solid { pose, size: [2.0 * rad; 3], color: grey }),
                    }
                }
                out.push(robot);
            }
        }
        if let Some(w) = self.world.as_mut() {
            w.entities(r, out);
        }
    }
}
