//! ROS 2 on the wire: the CDR writer of the messages that have variable-length fields (the
//! standard `sensor_msgs`, `tf2_msgs` and `foxglove_msgs` types), their `ros2msg` schema
//! texts with dependencies as MCAP wants them, the QoS a rosbag2 reader expects on every
//! channel, and the `edan_msgs` package (its `.msg` files, `package.xml` and
//! `CMakeLists.txt`, buildable by colcon) generated from the one field list of each edan
//! message ([`crate::cdr::Fields`]). The recorder's ROS 2 mode (`--ros2`) writes every
//! channel with these; the default mode writes `/tf` and `/scene` as Foxglove JSON.

use crate::cdr::{self, Fields};
use crate::messages::*;
use crate::viz::{Entity, Solid, Tf};
use edan_hw::{CommandFrame, DepthImage, GroundTruth, InputFrame, SensorFrame};
use nalgebra::{Rotation3, UnitQuaternion};

/// The separator between a ROS 2 message definition and each of its dependencies in an MCAP
/// `ros2msg` schema.
macro_rules! sep {
    () => {
        "================================================================================\n"
    };
}

macro_rules! time_dep {
    () => {
        concat!(sep!(), "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n")
    };
}

macro_rules! header_dep {
    () => {
        concat!(sep!(), "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n", time_dep!())
    };
}

macro_rules! vector3_dep {
    () => {
        concat!(sep!(), "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n")
    };
}

macro_rules! quaternion_dep {
    () => {
        concat!(sep!(), "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n")
    };
}

/// `sensor_msgs/msg/Image`, the schema of `/depth`: `32FC1`, metres along the optical axis
/// (REP 118), in [`crate::record::CAMERA_FRAME`].
pub const IMAGE_SCHEMA: &str = concat!(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
    header_dep!()
);

/// `sensor_msgs/msg/CameraInfo`, the schema of `/depth/camera_info`.
pub const CAMERA_INFO_SCHEMA: &str = concat!(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi\n",
    header_dep!(),
    sep!(),
    "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
);

/// `tf2_msgs/msg/TFMessage`, the schema of `/tf` in a ROS 2 recording.
pub const TF_SCHEMA: &str = concat!(
    "geometry_msgs/TransformStamped[] transforms\n",
    sep!(),
    "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n",
    header_dep!(),
    sep!(),
    "MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n",
    vector3_dep!(),
    quaternion_dep!()
);

/// `foxglove_msgs/msg/SceneUpdate` (foxglove_msgs 3), the schema of `/scene` in a ROS 2
/// recording: every primitive type, field for field as Foxglove defines them.
pub const SCENE_SCHEMA: &str = concat!(
    "foxglove_msgs/SceneEntityDeletion[] deletions\nfoxglove_msgs/SceneEntity[] entities\n",
    sep!(),
    "MSG: foxglove_msgs/SceneEntityDeletion\nuint8 MATCHING_ID=0\nuint8 ALL=1\nbuiltin_interfaces/Time timestamp\nuint8 type\nstring id\n",
    sep!(),
    "MSG: foxglove_msgs/SceneEntity\nbuiltin_interfaces/Time timestamp\nstring frame_id\nstring id\nbuiltin_interfaces/Duration lifetime\nbool frame_locked\n",
    "foxglove_msgs/KeyValuePair[] metadata\nfoxglove_msgs/ArrowPrimitive[] arrows\nfoxglove_msgs/CubePrimitive[] cubes\n",
    "foxglove_msgs/SpherePrimitive[] spheres\nfoxglove_msgs/CylinderPrimitive[] cylinders\nfoxglove_msgs/LinePrimitive[] lines\n",
    "foxglove_msgs/TriangleListPrimitive[] triangles\nfoxglove_msgs/TextPrimitive[] texts\nfoxglove_msgs/ModelPrimitive[] models\n",
    time_dep!(),
    sep!(),
    "MSG: builtin_interfaces/Duration\nint32 sec\nuint32 nanosec\n",
    sep!(),
    "MSG: foxglove_msgs/KeyValuePair\nstring key\nstring value\n",
    sep!(),
    "MSG: foxglove_msgs/ArrowPrimitive\ngeometry_msgs/Pose pose\nfloat64 shaft_length\nfloat64 shaft_diameter\nfloat64 head_length\nfloat64 head_diameter\nfoxglove_msgs/Color color\n",
    sep!(),
    "MSG: foxglove_msgs/CubePrimitive\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 size\nfoxglove_msgs/Color color\n",
    sep!(),
    "MSG: foxglove_msgs/SpherePrimitive\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 size\nfoxglove_msgs/Color color\n",
    sep!(),
    "MSG: foxglove_msgs/CylinderPrimitive\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 size\nfloat64 bottom_scale\nfloat64 top_scale\nfoxglove_msgs/Color color\n",
    sep!(),
    "MSG: foxglove_msgs/LinePrimitive\nuint8 LINE_STRIP=0\nuint8 LINE_LOOP=1\nuint8 LINE_LIST=2\nuint8 type\ngeometry_msgs/Pose pose\nfloat64 thickness\nbool scale_invariant\n",
    "geometry_msgs/Point[] points\nfoxglove_msgs/Color color\nfoxglove_msgs/Color[] colors\nuint32[] indices\n",
    sep!(),
    "MSG: foxglove_msgs/TriangleListPrimitive\ngeometry_msgs/Pose pose\ngeometry_msgs/Point[] points\nfoxglove_msgs/Color color\nfoxglove_msgs/Color[] colors\nuint32[] indices\n",
    sep!(),
    "MSG: foxglove_msgs/TextPrimitive\ngeometry_msgs/Pose pose\nbool billboard\nfloat64 font_size\nbool scale_invariant\nfoxglove_msgs/Color color\nstring text\n",
    sep!(),
    "MSG: foxglove_msgs/ModelPrimitive\ngeometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nfoxglove_msgs/Color color\nbool override_color\nstring url\nstring media_type\nuint8[] data\n",
    sep!(),
    "MSG: foxglove_msgs/Color\nfloat64 r\nfloat64 g\nfloat64 b\nfloat64 a\n",
    sep!(),
    "MSG: geometry_msgs/Pose\ngeometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n",
    sep!(),
    "MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n",
    vector3_dep!(),
    quaternion_dep!()
);

/// The QoS profile rosbag2 records with each channel (`offered_qos_profiles`, as ROS 2
/// Humble writes it): reliable, volatile, keep-all history, no deadline, lifespan or lease.
pub const QOS_PROFILES: &str = "- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n    sec: 9223372036\n    nsec: 854775807\n  lifespan:\n    sec: 9223372036\n    nsec: 854775807\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 9223372036\n    nsec: 854775807\n  avoid_ros_namespace_conventions: false\n";

/// A CDR (XCDR1, little endian) message body being written after its 4-byte encapsulation
/// header; alignment counts from the end of that header.
pub struct Cdr<'a>(&'a mut Vec<u8>);

impl<'a> Cdr<'a> {
    /// Start a message in `out` (cleared).
    pub fn new(out: &'a mut Vec<u8>) -> Self {
        out.clear();
        out.extend_from_slice(&[0, 1, 0, 0]);
        Cdr(out)
    }
    fn align(&mut self, n: usize) {
        while (self.0.len() - 4) % n != 0 {
            self.0.push(0);
        }
    }
    /// A `uint8` (or `bool`).
    pub fn u8(&mut self, x: u8) {
        self.0.push(x);
    }
    /// A `uint32` (or a sequence's length).
    pub fn u32(&mut self, x: u32) {
        self.align(4);
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    /// A `float64`.
    pub fn f64(&mut self, x: f64) {
        self.align(8);
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    /// A `string`: length with its terminating NUL, the bytes, the NUL.
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
    /// A `builtin_interfaces/Time` of `t_ns` (seconds saturate at `i32::MAX`).
    pub fn time(&mut self, t_ns: u64) {
        self.u32((t_ns / 1_000_000_000).min(i32::MAX as u64) as u32);
        self.u32((t_ns % 1_000_000_000) as u32);
    }
    /// A `std_msgs/Header`.
    pub fn header(&mut self, t_ns: u64, frame: &str) {
        self.time(t_ns);
        self.string(frame);
    }
    /// Raw bytes (a `uint8[]`'s data after its length).
    pub fn bytes(&mut self, b: &[u8]) {
        self.0.extend_from_slice(b);
    }
    fn xyz(&mut self, v: [f64; 3]) {
        for x in v {
            self.f64(x);
        }
    }
    fn pose(&mut self, p: [f64; 3], q: [f64; 4]) {
        self.xyz(p);
        for x in q {
            self.f64(x);
        }
    }
}

/// CDR of a depth image as `sensor_msgs/msg/Image` ([`IMAGE_SCHEMA`]).
pub fn encode_depth(img: &DepthImage, out: &mut Vec<u8>) {
    let n = (img.width as usize * img.height as usize).min(img.depth_m.len());
    let mut c = Cdr::new(out);
    c.header(img.stamp.time_ns, crate::record::CAMERA_FRAME);
    c.u32(img.height);
    c.u32(img.width);
    c.string("32FC1");
    c.u8(0);
    c.u32(img.width * 4);
    c.u32((n * 4) as u32);
    for z in &img.depth_m[..n] {
        c.bytes(&z.to_le_bytes());
    }
}

/// CDR of the depth camera's calibration as `sensor_msgs/msg/CameraInfo`
/// ([`CAMERA_INFO_SCHEMA`]): the pinhole of the image's intrinsics, no distortion.
pub fn encode_camera_info(img: &DepthImage, out: &mut Vec<u8>) {
    let k = img.intrinsics;
    let mut c = Cdr::new(out);
    c.header(img.stamp.time_ns, crate::record::CAMERA_FRAME);
    c.u32(img.height);
    c.u32(img.width);
    c.string("plumb_bob");
    c.u32(5);
    for _ in 0..5 {
        c.f64(0.0);
    }
    for v in [k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0] {
        c.f64(v);
    }
    for v in [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0] {
        c.f64(v);
    }
    for v in [k.fx, 0.0, k.cx, 0.0, 0.0, k.fy, k.cy, 0.0, 0.0, 0.0, 1.0, 0.0] {
        c.f64(v);
    }
    for _ in 0..6 {
        c.u32(0); // binning x, y; roi x_offset, y_offset, height, width
    }
    c.u8(0); // roi do_rectify
}

/// CDR of a tick's transforms as `tf2_msgs/msg/TFMessage` ([`TF_SCHEMA`]).
pub fn encode_tf(t_ns: u64, tfs: &[Tf], out: &mut Vec<u8>) {
    let mut c = Cdr::new(out);
    c.u32(tfs.len() as u32);
    for t in tfs {
        c.header(t_ns, t.parent);
        c.string(t.child);
        c.pose(t.p, t.q);
    }
}

fn solid(c: &mut Cdr, s: &Solid) {
    let q = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(s.pose.rot));
    c.pose([s.pose.trans.x, s.pose.trans.y, s.pose.trans.z], [q.i, q.j, q.k, q.w]);
    c.xyz(s.size);
}

fn color(c: &mut Cdr, rgba: [f64; 4]) {
    for x in rgba {
        c.f64(x);
    }
}

/// CDR of a scene as `foxglove_msgs/msg/SceneUpdate` ([`SCENE_SCHEMA`]): every entity in
/// `world`, no deletions (each update replaces the entities of the same id).
pub fn encode_scene(t_ns: u64, entities: &[Entity], out: &mut Vec<u8>) {
    let mut c = Cdr::new(out);
    c.u32(0); // deletions
    c.u32(entities.len() as u32);
    for e in entities {
        c.time(t_ns);
        c.string(crate::viz::WORLD_FRAME);
        c.string(&e.id);
        c.time(0); // lifetime: until replaced
        c.u8(0); // frame_locked
        c.u32(0); // metadata
        c.u32(0); // arrows
        c.u32(e.cubes.len() as u32);
        for s in &e.cubes {
            solid(&mut c, s);
            color(&mut c, s.color);
        }
        c.u32(e.spheres.len() as u32);
        for s in &e.spheres {
            solid(&mut c, s);
            color(&mut c, s.color);
        }
        c.u32(e.cylinders.len() as u32);
        for s in &e.cylinders {
            solid(&mut c, s);
            c.f64(1.0); // bottom_scale
            c.f64(1.0); // top_scale
            color(&mut c, s.color);
        }
        for _ in 0..4 {
            c.u32(0); // lines, triangles, texts, models
        }
    }
}

/// One message definition of the `edan_msgs` package: its type name and `.msg` text.
pub struct MsgDef {
    /// `edan_msgs/msg/SensorFrame`.
    pub type_name: &'static str,
    /// The `.msg` text.
    pub text: String,
}

fn def<T: Fields>() -> MsgDef {
    MsgDef { type_name: T::TYPE, text: cdr::schema::<T>() }
}

/// Every message type of `edan_msgs`, in the recording's channel order.
pub fn edan_msgs() -> Vec<MsgDef> {
    vec![
        def::<SensorFrame>(),
        def::<InputFrame>(),
        def::<EventFrame>(),
        def::<CommandFrame>(),
        def::<RobotState>(),
        def::<GroundTruth>(),
        def::<LoopStats>(),
        def::<DoorMsg>(),
    ]
}

/// The `edan_msgs` ROS 2 package as (relative path, contents): `package.xml`,
/// `CMakeLists.txt` (`rosidl_generate_interfaces`) and `msg/<Type>.msg` for every type the
/// recordings use. Only primitive fields: the package depends on nothing but rosidl.
pub fn edan_msgs_package() -> Vec<(String, String)> {
    let defs = edan_msgs();
    let version = env!("CARGO_PKG_VERSION");
    let mut files = Vec::new();
    let names: Vec<&str> = defs.iter().map(|d| d.type_name.rsplit('/').next().unwrap_or(d.type_name)).collect();
    files.push((
        "package.xml".to_string(),
        format!(
            r#"<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>edan_msgs</name>
  <version>{version}</version>
  <description>The messages of edan recordings (MCAP, --ros2): sensor, input, event and command frames, the robot's state, the simulator's ground truth, loop statistics and door detections. Generated by `edan msgs --export`; do not edit.</description>
  <maintainer email="edan@example.org">edan developers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
"#
        ),
    ));
    let list: Vec<String> = names.iter().map(|n| format!("  \"msg/{n}.msg\"")).collect();
    files.push((
        "CMakeLists.txt".to_string(),
        format!(
            "# Generated by `edan msgs --export`; do not edit.\ncmake_minimum_required(VERSION 3.8)\nproject(edan_msgs)\n\nfind_package(ament_cmake REQUIRED)\nfind_package(rosidl_default_generators REQUIRED)\n\nrosidl_generate_interfaces(${{PROJECT_NAME}}\n{}\n)\n\nament_export_dependencies(rosidl_default_runtime)\nament_package()\n",
            list.join("\n")
        ),
    ));
    for (d, n) in defs.iter().zip(&names) {
        files.push((format!("msg/{n}.msg"), format!("# {} (generated by edan from its field list; do not edit)\n{}", d.type_name, d.text)));
    }
    files
}

/// Why a name is not a valid ROS 2 field name (rosidl: lower case letters, digits and single
/// underscores, starting with a letter, not ending with an underscore), if it is not.
pub fn field_name_error(name: &str) -> Option<&'static str> {
    let mut chars = name.chars();
    match chars.next() {
        Some(c) if c.is_ascii_lowercase() => {}
        _ => return Some("must start with a lower-case letter"),
    }
    if !name.chars().all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_') {
        return Some("may hold only lower-case letters, digits and underscores");
    }
    if name.contains("__") {
        return Some("may not hold two underscores in a row");
    }
    if name.ends_with('_') {
        return Some("may not end with an underscore");
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every field of every edan message is a name rosidl accepts, and not a keyword of the
    /// languages rosidl generates (C, C++, Python), which would break the package's build.
    #[test]
    fn edan_msgs_field_names_build_with_rosidl() {
        const KEYWORDS: &[&str] = &[
            "and",
            "as",
            "assert",
            "break",
            "class",
            "continue",
            "def",
            "del",
            "elif",
            "else",
            "except",
            "finally",
            "for",
            "from",
            "global",
            "if",
            "import",
            "in",
            "is",
            "lambda",
            "not",
            "or",
            "pass",
            "raise",
            "return",
            "try",
            "while",
            "with",
            "yield",
            "auto",
            "bool",
            "case",
            "char",
            "const",
            "default",
            "delete",
            "do",
            "double",
            "enum",
            "explicit",
            "extern",
            "float",
            "friend",
            "goto",
            "int",
            "long",
            "namespace",
            "new",
            "operator",
            "private",
            "protected",
            "public",
            "register",
            "short",
            "signed",
            "sizeof",
            "static",
            "struct",
            "switch",
            "template",
            "this",
            "throw",
            "typedef",
            "union",
            "unsigned",
            "using",
            "virtual",
            "void",
            "volatile",
        ];
        let mut seen = 0;
        for d in edan_msgs() {
            let name = d.type_name.rsplit('/').next().unwrap();
            assert!(name.chars().next().unwrap().is_ascii_uppercase() && name.chars().all(|c| c.is_ascii_alphanumeric()), "{name}");
            assert!(d.type_name.starts_with("edan_msgs/msg/"), "{}", d.type_name);
            let mut fields = std::collections::BTreeSet::new();
            for line in d.text.lines() {
                let (ty, field) = line.split_once(' ').unwrap();
                assert!(ty.starts_with("uint") || ty.starts_with("float64"), "{}: {line}", d.type_name);
                assert_eq!(field_name_error(field), None, "{}: field {field}", d.type_name);
                assert!(!KEYWORDS.contains(&field), "{}: field {field} is a keyword", d.type_name);
                assert!(fields.insert(field.to_string()), "{}: field {field} twice", d.type_name);
                seen += 1;
            }
        }
        assert!(seen > 50, "{seen} fields");
        // The rule itself refuses what rosidl refuses.
        for bad in ["Arm_q", "arm__q", "arm_q_", "_arm", "arm-q", "2arm", ""] {
            assert!(field_name_error(bad).is_some(), "{bad}");
        }
    }

    /// The package in the repository (`ros2/edan_msgs`) is what the code generates: it cannot
    /// drift from the recordings' schemas.
    #[test]
    fn packaged_edan_msgs_is_current() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../ros2/edan_msgs");
        for (rel, text) in edan_msgs_package() {
            let path = root.join(&rel);
            let on_disk =
                std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e} (run `edan msgs --export ros2`)", path.display()));
            assert_eq!(on_disk, text, "{} differs from the generated package: run `edan msgs --export ros2`", path.display());
        }
        let n = std::fs::read_dir(root.join("msg")).unwrap().count();
        assert_eq!(n, edan_msgs().len(), "ros2/edan_msgs/msg holds files the code does not generate");
    }

    /// The TFMessage layout: a sequence of TransformStamped, each header, child and the
    /// 7 float64 of its transform, aligned to 8 from the end of the encapsulation header.
    #[test]
    fn tf_cdr_layout() {
        let tfs = [Tf { parent: "world", child: "odom", p: [1.0, 2.0, 3.0], q: [0.0, 0.0, 0.0, 1.0] }];
        let mut out = Vec::new();
        encode_tf(1_500_000_000, &tfs, &mut out);
        let b = &out[4..];
        assert_eq!(u32::from_le_bytes(b[0..4].try_into().unwrap()), 1);
        assert_eq!(u32::from_le_bytes(b[4..8].try_into().unwrap()), 1); // sec
        assert_eq!(u32::from_le_bytes(b[8..12].try_into().unwrap()), 500_000_000);
        assert_eq!(u32::from_le_bytes(b[12..16].try_into().unwrap()), 6); // "world\0"
        assert_eq!(&b[16..22], b"world\0");
        assert_eq!(u32::from_le_bytes(b[24..28].try_into().unwrap()), 5); // "odom\0", aligned to 4
        assert_eq!(&b[28..33], b"odom\0");
        // translation x aligned to 8 (offset 40 relative to the body)
        assert_eq!(f64::from_le_bytes(b[40..48].try_into().unwrap()), 1.0);
        assert_eq!(f64::from_le_bytes(b[88..96].try_into().unwrap()), 1.0); // w
        assert_eq!(b.len(), 96);
    }
}
