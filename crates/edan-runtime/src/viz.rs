//! Foxglove 3D topics of a recording, made on the recorder thread at the viewing rate:
//! `/scene` (`foxglove.SceneUpdate`): the robot's links as the URDF's visual primitives,
//! posed by forward kinematics of the recorded joint angles on the chair's true pose (or the
//! odometry pose without ground truth), and whatever the caller's [`WorldView`] draws of
//! the world around it (the simulator's room and door). JSON encoding with a JSON schema,
//! which Foxglove reads as is.

use crate::record::{RunInfo, TickRecord};
use edan_model::{Data, FrameIndex, Model, Se3, edan, forward_kinematics, update_frame_placement};
use nalgebra::{Rotation3, UnitQuaternion};

/// What the recorder draws of the world beyond the robot (a simulated backend knows its
/// scene; a hardware backend may know a map). Runs on the recorder thread.
pub trait WorldView: Send {
    /// Append the world's entities at this tick (JSON objects of `foxglove.SceneEntity`,
    /// made with [`entity`]).
    fn entities(&mut self, stamp_json: &str, r: &TickRecord, out: &mut Vec<String>);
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

/// A pose as Foxglove's JSON `Pose`.
pub fn pose_json(x: &Se3) -> String {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(x.rot));
    format!(
        r#"{{"position":{{"x":{},"y":{},"z":{}}},"orientation":{{"x":{},"y":{},"z":{},"w":{}}}}}"#,
        x.trans.x, x.trans.y, x.trans.z, q.i, q.j, q.k, q.w
    )
}

/// A colour as Foxglove's JSON `Color`.
pub fn color(r: f64, g: f64, b: f64, a: f64) -> String {
    format!(r#"{{"r":{r},"g":{g},"b":{b},"a":{a}}}"#)
}

/// A `foxglove.SceneEntity` in the frame `world` of cubes, cylinders and spheres (JSON
/// primitives), stamped with `stamp_json` (`{"sec":..,"nsec":..}`).
pub fn entity(stamp_json: &str, id: &str, cubes: &[String], cylinders: &[String], spheres: &[String]) -> String {
    format!(
        r#"{{"timestamp":{stamp_json},"frame_id":"world","id":"{id}","lifetime":{{"sec":0,"nsec":0}},"frame_locked":false,"metadata":[],"arrows":[],"cubes":[{}],"spheres":[{}],"cylinders":[{}],"lines":[],"triangles":[],"texts":[],"models":[]}}"#,
        cubes.join(","),
        spheres.join(","),
        cylinders.join(",")
    )
}

/// A JSON `CubePrimitive` of `size` at `x`.
pub fn cube(x: &Se3, size: [f64; 3], color_json: &str) -> String {
    format!(r#"{{"pose":{},"size":{{"x":{},"y":{},"z":{}}},"color":{color_json}}}"#, pose_json(x), size[0], size[1], size[2])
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

    /// The `/scene` message for a tick.
    pub fn scene_update(&mut self, t_ns: u64, r: &TickRecord) -> String {
        let (sec, nsec) = (t_ns / 1_000_000_000, t_ns % 1_000_000_000);
        let stamp = format!(r#"{{"sec":{sec},"nsec":{nsec}}}"#);
        let mut entities = Vec::new();
        // The robot on the chair's pose in the floor frame.
        let xi = match &r.truth {
            Some(g) => g.chair,
            None => r.state.chair_pose,
        };
        let x_fc = Se3::planar(xi);
        if let (Some(m), Some(d)) = (&self.model, self.data.as_mut()) {
            if r.sensor.arm.q.iter().all(|x| x.is_finite()) {
                forward_kinematics(m, d, &r.sensor.arm.q);
                let (mut cubes, mut cyls, mut sph) = (Vec::new(), Vec::new(), Vec::new());
                let grey = color(0.55, 0.6, 0.65, 1.0);
                for p in &self.parts {
                    let x = x_fc.mul(&update_frame_placement(m, d, p.frame)).mul(&p.origin);
                    match p.shape {
                        Shape::Cube(s) => cubes.push(cube(&x, s, &grey)),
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
                entities.push(entity(&stamp, "robot", &cubes, &cyls, &sph));
            }
        }
        if let Some(w) = self.world.as_mut() {
            w.entities(&stamp, r, &mut entities);
        }
        format!(r#"{{"deletions":[],"entities":[{}]}}"#, entities.join(","))
    }
}
