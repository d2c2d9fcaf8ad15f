//! MCAP recording on its own thread: the control thread hands each tick's messages over a
//! bounded queue (preallocated, no I/O on the control thread); the recorder encodes them as
//! CDR with ROS 2 `.msg` schemas (self-describing: Foxglove and the Python `mcap` readers
//! decode every channel) and writes lz4-compressed chunks. In lockstep the control thread
//! waits for room (nothing is dropped, the run stays deterministic); in wall-clock mode it
//! never waits: a full queue drops the tick's record and the drop is counted in `/loop`.

use crate::cdr::{self, Fields};
use crate::messages::*;
use crate::viz::WorldView;
use edan_hw::{CommandFrame, DepthImage, GroundTruth, InputFrame, SensorFrame};
use std::collections::BTreeMap;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// Every topic a recording holds, in channel order.
pub const TOPICS: [&str; 12] = [
    "/sensor",
    "/input",
    "/events",
    "/command",
    "/state",
    "/ground_truth",
    "/loop",
    "/tf",
    "/scene",
    "/depth",
    "/door",
    "/depth/camera_info",
];

/// The frame of the depth images (`camera_optical` of the URDF: z along the view, x right,
/// y down, as REP 103 has optical frames).
pub const CAMERA_FRAME: &str = "camera_optical";

/// Depth images buffered between the control thread and the recorder.
const DEPTH_POOL: usize = 3;

enum Item {
    Tick(TickRecord),
    Depth(Box<DepthImage>),
}

/// One tick's messages.
#[derive(Clone, Copy, Debug, Default)]
pub struct TickRecord {
    /// Sensor frame the tick used.
    pub sensor: SensorFrame,
    /// Input frame the tick used.
    pub input: InputFrame,
    /// Events the tick took (written only when there are any).
    pub events: EventFrame,
    /// Command it produced.
    pub command: CommandFrame,
    /// State after it.
    pub state: RobotState,
    /// Ground truth (simulated backends).
    pub truth: Option<GroundTruth>,
    /// Loop statistics (written at 10 Hz).
    pub stats: Option<LoopStats>,
    /// A door detection the tick took.
    pub door: Option<DoorMsg>,
}

/// What a recording says about itself (MCAP metadata record `edan`).
#[derive(Clone, Debug, Default)]
pub struct RunInfo {
    /// `lockstep` or `realtime`.
    pub clock: String,
    /// The configuration file's text.
    pub config_toml: String,
    /// The robot's URDF (its text), what replay builds the model from.
    pub urdf: String,
    /// Where that URDF was read from (for messages).
    pub urdf_path: String,
    /// The simulated world's scene text (simulated backends; empty on hardware). The
    /// robot program never reads it; plots and the simulator's tools do.
    pub scene_toml: String,
    /// The scene file's path.
    pub scene_path: String,
    /// The scenario's text, when a scenario ran.
    pub scenario_toml: String,
    /// Seed.
    pub seed: u64,
    /// Backend name.
    pub backend: String,
    /// The task files' texts, in the configuration's `daemon.tasks` order.
    pub tasks_toml: Vec<String>,
}

impl RunInfo {
    fn to_map(&self) -> BTreeMap<String, String> {
        let mut m = BTreeMap::new();
        m.insert("version".into(), env!("CARGO_PKG_VERSION").into());
        m.insert("clock".into(), self.clock.clone());
        m.insert("config_toml".into(), self.config_toml.clone());
        m.insert("urdf".into(), self.urdf.clone());
        m.insert("urdf_path".into(), self.urdf_path.clone());
        m.insert("scene_toml".into(), self.scene_toml.clone());
        m.insert("scene_path".into(), self.scene_path.clone());
        m.insert("scenario_toml".into(), self.scenario_toml.clone());
        m.insert("seed".into(), self.seed.to_string());
        m.insert("backend".into(), self.backend.clone());
        for (i, t) in self.tasks_toml.iter().enumerate() {
            m.insert(format!("task_toml_{i}"), t.clone());
        }
        m
    }
    /// From the metadata map.
    pub fn from_map(m: &BTreeMap<String, String>) -> RunInfo {
        let g = |k: &str| m.get(k).cloned().unwrap_or_default();
        RunInfo {
            clock: g("clock"),
            config_toml: g("config_toml"),
            urdf: g("urdf"),
            urdf_path: g("urdf_path"),
            scene_toml: g("scene_toml"),
            scene_path: g("scene_path"),
            scenario_toml: g("scenario_toml"),
            seed: g("seed").parse().unwrap_or(0),
            backend: g("backend"),
            tasks_toml: (0..).map_while(|i| m.get(&format!("task_toml_{i}")).cloned()).collect(),
        }
    }
}

/// What the recorder wrote.
#[derive(Clone, Debug, Default)]
pub struct RecordSummary {
    /// File.
    pub path: PathBuf,
    /// Messages per topic.
    pub messages: BTreeMap<String, u64>,
    /// Ticks recorded.
    pub ticks: u64,
}

/// The control thread's end of the recorder.
pub struct Recorder {
    tx: Option<SyncSender<Item>>,
    pool: Receiver<Box<DepthImage>>,
    pool_ret: SyncSender<Box<DepthImage>>,
    /// Depth images not recorded because no buffer was free (wall-clock mode only).
    pub depth_drops: u64,
    thread: Option<JoinHandle<Result<RecordSummary, RecordError>>>,
    /// Records dropped because the queue was full (wall-clock mode only).
    pub drops: u64,
    blocking: bool,
}

/// An error of the recorder.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The file could not be created.
    #[error("cannot create recording {path}: {source}")]
    Create {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// Writing failed (disk full, file gone).
    #[error("{path}: {what}")]
    Write {
        /// File.
        path: String,
        /// mcap's message.
        what: String,
    },
    /// The recorder thread could not start.
    #[error("cannot start the recorder thread: {0}")]
    Thread(std::io::Error),
    /// The recorder thread panicked; the file ends at its last complete chunk.
    #[error("the recorder thread panicked")]
    Panicked,
}

impl Recorder {
    /// Start a recorder writing `path`; `queue` ticks of buffer (allocated here, once);
    /// `blocking` waits for room (lockstep) instead of dropping (wall clock). `viz_rate_hz`
    /// is the rate of the Foxglove `/tf` and `/scene` topics; `world` draws what the robot
    /// is in (the simulator's room), if the caller knows it.
    pub fn start(
        path: &Path,
        info: &RunInfo,
        queue: usize,
        blocking: bool,
        viz_rate_hz: f64,
        world: Option<Box<dyn WorldView>>,
    ) -> Result<Recorder, RecordError> {
        Self::start_with(Some(path), None, info, queue, blocking, viz_rate_hz, world)
    }

    /// [`Recorder::start`] writing `path` if given and serving the same messages on the live
    /// view `live` if given (with neither, it only counts).
    #[allow(clippy::too_many_arguments)]
    pub fn start_with(
        path: Option<&Path>,
        live: Option<crate::live::Live>,
        info: &RunInfo,
        queue: usize,
        blocking: bool,
        viz_rate_hz: f64,
        world: Option<Box<dyn WorldView>>,
    ) -> Result<Recorder, RecordError> {
        let file = match path {
            Some(p) => Some(File::create(p).map_err(|source| RecordError::Create { path: p.display().to_string(), source })?),
            None => None,
        };
        let (tx, rx) = sync_channel::<Item>(queue);
        // Depth-image buffers, allocated once, cycling control thread → recorder → pool.
        let (pool_tx, pool) = sync_channel::<Box<DepthImage>>(DEPTH_POOL);
        for _ in 0..DEPTH_POOL {
            let _ = pool_tx.send(DepthImage::boxed()); // capacity DEPTH_POOL: never full here
        }
        let pool_ret = pool_tx.clone();
        let info = info.clone();
        let p = path.map(Path::to_path_buf).unwrap_or_default();
        let viz_period_ns = (1e9 / viz_rate_hz.clamp(0.1, 100.0)) as u64;
        let thread = std::thread::Builder::new()
            .name("edan-recorder".into())
            .spawn(move || write_loop(file, p, info, rx, pool_tx, viz_period_ns, world, live))
            .map_err(RecordError::Thread)?;
        Ok(Recorder { tx: Some(tx), pool, pool_ret, depth_drops: 0, thread: Some(thread), drops: 0, blocking })
    }

    /// Hand one tick over (a copy into the preallocated queue: no allocation).
    pub fn push(&mut self, r: &TickRecord) {
        let Some(tx) = &self.tx else { return };
        let ok = if self.blocking { tx.send(Item::Tick(*r)).is_ok() } else { tx.try_send(Item::Tick(*r)).is_ok() };
        if !ok {
            self.drops += 1;
        }
    }

    /// Hand a depth image over (copied into a pooled buffer: no allocation). In lockstep
    /// this waits for a free buffer; in wall-clock mode a busy pool drops the image, counted.
    pub fn push_depth(&mut self, img: &DepthImage) {
        let Some(tx) = &self.tx else { return };
        let b = if self.blocking { self.pool.recv().ok() } else { self.pool.try_recv().ok() };
        let Some(mut b) = b else {
            self.depth_drops += 1;
            return;
        };
        let n = (img.width as usize * img.height as usize).min(img.depth_m.len());
        b.stamp = img.stamp;
        b.width = img.width;
        b.height = img.height;
        b.intrinsics = img.intrinsics;
        b.x_camera_in_chair = img.x_camera_in_chair;
        b.depth_m[..n].copy_from_slice(&img.depth_m[..n]);
        let sent = if self.blocking {
            tx.send(Item::Depth(b)).map_err(|e| e.0)
        } else {
            tx.try_send(Item::Depth(b)).map_err(|e| match e {
                std::sync::mpsc::TrySendError::Full(i) | std::sync::mpsc::TrySendError::Disconnected(i) => i,
            })
        };
        if let Err(item) = sent {
            self.depth_drops += 1;
            if let Item::Depth(b) = item {
                let _ = self.pool_ret.try_send(b); // the buffer goes back to the pool
            }
        }
    }

    /// Close the queue, let the recorder write the summary, and wait for it.
    pub fn finish(mut self) -> Result<RecordSummary, RecordError> {
        self.tx.take();
        match self.thread.take() {
            Some(t) => t.join().map_err(|_| RecordError::Panicked)?,
            None => Err(RecordError::Panicked), // `finish` consumes the recorder: never twice
        }
    }
}

impl Drop for Recorder {
    fn drop(&mut self) {
        self.tx.take();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Where the odometry frame is in the world, from the recording's first tick: the chair's true
/// pose composed with the inverse of its odometry pose (the start pose; odometry starts
/// there), or the identity when that tick has no ground truth (a robot that knows no world:
/// `world` is `odom`). Planar (x, y, yaw); fixed for the whole recording.
pub fn world_to_odom(first: &TickRecord) -> [f64; 3] {
    let Some(g) = &first.truth else { return [0.0; 3] };
    let o = first.state.chair_pose;
    let th = g.chair[2] - o[2];
    let (s, c) = th.sin_cos();
    [g.chair[0] - (c * o[0] - s * o[1]), g.chair[1] - (s * o[0] + c * o[1]), th]
}

/// Translation and unit quaternion (x, y, z, w) of a column-major homogeneous 4×4 matrix.
fn pose_of(m: &[f64; 16]) -> ([f64; 3], [f64; 4]) {
    let r = nalgebra::Matrix3::new(m[0], m[4], m[8], m[1], m[5], m[9], m[2], m[6], m[10]);
    let q = nalgebra::UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(r));
    ([m[12], m[13], m[14]], [q.i, q.j, q.k, q.w])
}

/// `/tf` of a tick: one tree rooted at `world` (REP 105): `world → odom` (the start pose,
/// [`world_to_odom`]), `odom → base_link` (odometry), `base_link → tcp`, `tcp_target`,
/// `camera_optical` (once an image said where the camera is), and `world → base_link_true`
/// (ground truth, in simulation).
fn tf_json(t_ns: u64, r: &TickRecord, world_odom: [f64; 3], camera: Option<&[f64; 16]>) -> String {
    let (sec, nsec) = (t_ns / 1_000_000_000, t_ns % 1_000_000_000);
    let tr = |parent: &str, child: &str, p: [f64; 3], q: [f64; 4]| {
        format!(
            r#"{{"timestamp":{{"sec":{sec},"nsec":{nsec}}},"parent_frame_id":"{parent}","child_frame_id":"{child}","translation":{{"x":{},"y":{},"z":{}}},"rotation":{{"x":{},"y":{},"z":{},"w":{}}}}}"#,
            p[0], p[1], p[2], q[0], q[1], q[2], q[3]
        )
    };
    let yaw = |th: f64| [0.0, 0.0, (0.5 * th).sin(), (0.5 * th).cos()];
    let rv = |v: &[f64]| {
        let a = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if a < 1e-12 {
            [0.0, 0.0, 0.0, 1.0]
        } else {
            let s = (0.5 * a).sin() / a;
            [v[0] * s, v[1] * s, v[2] * s, (0.5 * a).cos()]
        }
    };
    let s = &r.state;
    let mut v = vec![
        tr("odom", "base_link", [s.chair_pose[0], s.chair_pose[1], 0.0], yaw(s.chair_pose[2])),
        tr("world", "odom", [world_odom[0], world_odom[1], 0.0], yaw(world_odom[2])),
        tr("base_link", "tcp", [s.ee_pose[0], s.ee_pose[1], s.ee_pose[2]], rv(&s.ee_pose[3..6])),
        tr("base_link", "tcp_target", [s.ee_target[0], s.ee_target[1], s.ee_target[2]], rv(&s.ee_target[3..6])),
    ];
    if let Some(m) = camera {
        let (p, q) = pose_of(m);
        v.push(tr("base_link", CAMERA_FRAME, p, q));
    }
    if let Some(g) = &r.truth {
        v.push(tr("world", "base_link_true", [g.chair[0], g.chair[1], 0.0], yaw(g.chair[2])));
    }
    format!(r#"{{"transforms":[{}]}}"#, v.join(","))
}

/// The separator between a ROS 2 message definition and its dependencies in an MCAP
/// `ros2msg` schema.
macro_rules! ros2_sep {
    () => {
        "================================================================================\n"
    };
}

/// `builtin_interfaces/Time` and `std_msgs/Header`, the dependencies of the image messages.
macro_rules! ros2_header_deps {
    () => {
        concat!(
            ros2_sep!(),
            "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n",
            ros2_sep!(),
            "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n"
        )
    };
}

/// `sensor_msgs/msg/Image` (ROS 2), the schema of `/depth`: `32FC1`, metres along the
/// optical axis (REP 118), in [`CAMERA_FRAME`].
pub const IMAGE_SCHEMA: &str = concat!(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n",
    ros2_header_deps!()
);

/// `sensor_msgs/msg/CameraInfo` (ROS 2), the schema of `/depth/camera_info`.
pub const CAMERA_INFO_SCHEMA: &str = concat!(
    "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi\n",
    ros2_header_deps!(),
    ros2_sep!(),
    "MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
);

/// A CDR (XCDR1, little endian) body after its 4-byte encapsulation header.
struct Cdr<'a>(&'a mut Vec<u8>);
impl<'a> Cdr<'a> {
    fn new(out: &'a mut Vec<u8>) -> Self {
        out.clear();
        out.extend_from_slice(&[0, 1, 0, 0]);
        Cdr(out)
    }
    fn align(&mut self, n: usize) {
        while (self.0.len() - 4) % n != 0 {
            self.0.push(0);
        }
    }
    fn u8(&mut self, x: u8) {
        self.0.push(x);
    }
    fn u32(&mut self, x: u32) {
        self.align(4);
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn f64(&mut self, x: f64) {
        self.align(8);
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.0.extend_from_slice(s.as_bytes());
        self.0.push(0);
    }
    fn header(&mut self, t_ns: u64, frame: &str) {
        let sec = (t_ns / 1_000_000_000).min(i32::MAX as u64) as u32;
        self.u32(sec);
        self.u32((t_ns % 1_000_000_000) as u32);
        self.string(frame);
    }
}

/// CDR of a depth image as `sensor_msgs/msg/Image` ([`IMAGE_SCHEMA`]).
pub fn encode_depth(img: &DepthImage, out: &mut Vec<u8>) {
    let n = (img.width as usize * img.height as usize).min(img.depth_m.len());
    let mut c = Cdr::new(out);
    c.header(img.stamp.time_ns, CAMERA_FRAME);
    c.u32(img.height);
    c.u32(img.width);
    c.string("32FC1");
    c.u8(0);
    c.u32(img.width * 4);
    c.u32((n * 4) as u32);
    for z in &img.depth_m[..n] {
        c.0.extend_from_slice(&z.to_le_bytes());
    }
}

/// CDR of the depth camera's calibration as `sensor_msgs/msg/CameraInfo`
/// ([`CAMERA_INFO_SCHEMA`]): the pinhole of the image's intrinsics, no distortion.
pub fn encode_camera_info(img: &DepthImage, out: &mut Vec<u8>) {
    let k = img.intrinsics;
    let mut c = Cdr::new(out);
    c.header(img.stamp.time_ns, CAMERA_FRAME);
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

/// Where the recorder's messages go: the MCAP file, the live view, or both.
struct Out {
    w: Option<mcap::Writer<File>>,
    live: Option<crate::live::Live>,
    ids: [u16; TOPICS.len()],
    seq: [u32; TOPICS.len()],
    path: PathBuf,
}

impl Out {
    fn err(&self, x: mcap::McapError) -> RecordError {
        RecordError::Write { path: self.path.display().to_string(), what: x.to_string() }
    }

    /// Channel `idx` of [`TOPICS`] with its schema.
    fn channel(&mut self, idx: usize, encoding: &str, schema_name: &str, schema_encoding: &str, schema: &[u8]) -> Result<(), RecordError> {
        let topic = TOPICS[idx];
        if let Some(w) = self.w.as_mut() {
            let r =
                w.add_schema(schema_name, schema_encoding, schema).and_then(|sid| w.add_channel(sid, topic, encoding, &BTreeMap::new()));
            match r {
                Ok(id) => self.ids[idx] = id,
                Err(x) => return Err(self.err(x)),
            }
        }
        if let Some(l) = self.live.as_mut() {
            l.channel(idx, topic, encoding, schema_name, schema_encoding, schema);
        }
        Ok(())
    }

    /// A CDR channel with its ROS 2 `.msg` schema.
    fn cdr(&mut self, idx: usize, schema_name: &str, schema: &str) -> Result<(), RecordError> {
        self.channel(idx, "cdr", schema_name, "ros2msg", schema.as_bytes())
    }

    fn put(&mut self, idx: usize, t: u64, data: &[u8]) -> Result<(), RecordError> {
        self.seq[idx] = self.seq[idx].wrapping_add(1);
        if let Some(w) = self.w.as_mut() {
            let h = mcap::records::MessageHeader { channel_id: self.ids[idx], sequence: self.seq[idx], log_time: t, publish_time: t };
            if let Err(x) = w.write_to_known_channel(&h, data) {
                return Err(self.err(x));
            }
        }
        if let Some(l) = &self.live {
            l.log(idx, t, data);
        }
        Ok(())
    }
}

#[allow(clippy::too_many_arguments)]
fn write_loop(
    file: Option<File>,
    path: PathBuf,
    info: RunInfo,
    rx: Receiver<Item>,
    pool: SyncSender<Box<DepthImage>>,
    viz_period_ns: u64,
    world: Option<Box<dyn WorldView>>,
    live: Option<crate::live::Live>,
) -> Result<RecordSummary, RecordError> {
    let e = |x: mcap::McapError| RecordError::Write { path: path.display().to_string(), what: x.to_string() };
    let opts = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Lz4))
        .chunk_size(Some(256 * 1024))
        .profile("edan")
        .library(concat!("edan ", env!("CARGO_PKG_VERSION")));
    let w = match file {
        Some(f) => {
            let mut w = opts.create(f).map_err(e)?;
            w.write_metadata(&mcap::records::Metadata { name: "edan".into(), metadata: info.to_map() }).map_err(e)?;
            Some(w)
        }
        None => None,
    };
    let mut out = Out { w, live, ids: [0; TOPICS.len()], seq: [0; TOPICS.len()], path: path.clone() };
    out.cdr(0, SensorFrame_TYPE, &cdr::schema::<SensorFrame>())?;
    out.cdr(1, <InputFrame as Fields>::TYPE, &cdr::schema::<InputFrame>())?;
    out.cdr(2, <EventFrame as Fields>::TYPE, &cdr::schema::<EventFrame>())?;
    out.cdr(3, <CommandFrame as Fields>::TYPE, &cdr::schema::<CommandFrame>())?;
    out.cdr(4, <RobotState as Fields>::TYPE, &cdr::schema::<RobotState>())?;
    out.cdr(5, <GroundTruth as Fields>::TYPE, &cdr::schema::<GroundTruth>())?;
    out.cdr(6, <LoopStats as Fields>::TYPE, &cdr::schema::<LoopStats>())?;
    out.channel(7, "json", "foxglove.FrameTransforms", "jsonschema", crate::viz::schema::frame_transforms().as_bytes())?;
    out.channel(8, "json", "foxglove.SceneUpdate", "jsonschema", crate::viz::schema::scene_update().as_bytes())?;
    out.cdr(9, "sensor_msgs/msg/Image", IMAGE_SCHEMA)?;
    out.cdr(10, <DoorMsg as Fields>::TYPE, &cdr::schema::<DoorMsg>())?;
    out.cdr(11, "sensor_msgs/msg/CameraInfo", CAMERA_INFO_SCHEMA)?;
    let mut viz = crate::viz::Viz::new(&info, world);
    let mut world_odom = None;
    let mut camera: Option<[f64; 16]> = None;
    let mut summary = RecordSummary { path: path.clone(), ..Default::default() };
    let mut buf = Vec::with_capacity(1024);
    let mut next_viz = 0u64;
    for item in rx {
        match item {
            Item::Depth(img) => {
                encode_depth(&img, &mut buf);
                out.put(9, img.stamp.time_ns, &buf)?;
                encode_camera_info(&img, &mut buf);
                out.put(11, img.stamp.time_ns, &buf)?;
                camera = Some(img.x_camera_in_chair);
                let _ = pool.try_send(img);
            }
            Item::Tick(r) => {
                let t = r.sensor.stamp.time_ns;
                let world_odom = *world_odom.get_or_insert_with(|| world_to_odom(&r));
                cdr::encode(&r.sensor, &mut buf);
                out.put(0, t, &buf)?;
                cdr::encode(&r.input, &mut buf);
                out.put(1, t, &buf)?;
                if r.events.count > 0 {
                    cdr::encode(&r.events, &mut buf);
                    out.put(2, t, &buf)?;
                }
                cdr::encode(&r.command, &mut buf);
                out.put(3, t, &buf)?;
                cdr::encode(&r.state, &mut buf);
                out.put(4, t, &buf)?;
                if let Some(g) = &r.truth {
                    cdr::encode(g, &mut buf);
                    out.put(5, t, &buf)?;
                }
                if let Some(s) = &r.stats {
                    cdr::encode(s, &mut buf);
                    out.put(6, t, &buf)?;
                }
                if let Some(d) = &r.door {
                    cdr::encode(d, &mut buf);
                    out.put(10, t, &buf)?;
                }
                summary.ticks += 1;
                if t >= next_viz {
                    next_viz = t + viz_period_ns;
                    out.put(7, t, tf_json(t, &r, world_odom, camera.as_ref()).as_bytes())?;
                    out.put(8, t, viz.scene_update(t, &r).as_bytes())?;
                }
            }
        }
    }
    if let Some(w) = out.w.as_mut() {
        w.finish().map_err(e)?;
    }
    for (k, topic) in TOPICS.iter().enumerate() {
        summary.messages.insert(topic.to_string(), out.seq[k] as u64);
    }
    Ok(summary)
}

#[allow(non_upper_case_globals)]
const SensorFrame_TYPE: &str = <SensorFrame as Fields>::TYPE;
