//! MCAP recording on its own thread: the control thread hands each tick's messages over a
//! bounded queue (preallocated, no I/O on the control thread); the recorder encodes them as
//! CDR with ROS 2 `.msg` schemas (self-describing: Foxglove and the Python `mcap` readers
//! decode every channel) and writes lz4-compressed chunks. In lockstep the control thread
//! waits for room (nothing is dropped, the run stays deterministic); in wall-clock mode it
//! never waits: a full queue drops the tick's record and the drop is counted in `/loop`.

use crate::cdr::{self, Fields};
use crate::messages::*;
use crate::ros2;
use crate::viz::{Entity, Tf, WorldView};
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
    /// Start a recorder writing `path` in the default format; `queue` ticks of buffer
    /// (allocated here, once); `blocking` waits for room (lockstep) instead of dropping (wall
    /// clock). `viz_rate_hz` is the rate of the `/tf` and `/scene` topics; `world` draws what
    /// the robot is in (the simulator's room), if the caller knows it.
    pub fn start(
        path: &Path,
        info: &RunInfo,
        queue: usize,
        blocking: bool,
        viz_rate_hz: f64,
        world: Option<Box<dyn WorldView>>,
    ) -> Result<Recorder, RecordError> {
        Self::start_with(Sink::file(path), info, queue, blocking, viz_rate_hz, world)
    }

    /// [`Recorder::start`] writing to `sink`: its file if it has one, in its format, and
    /// the same messages on its live view if it has one (with neither, it only counts).
    pub fn start_with(
        sink: Sink,
        info: &RunInfo,
        queue: usize,
        blocking: bool,
        viz_rate_hz: f64,
        world: Option<Box<dyn WorldView>>,
    ) -> Result<Recorder, RecordError> {
        let Sink { path, live, format } = sink;
        let file = match &path {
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
        let p = path.unwrap_or_default();
        let viz_period_ns = (1e9 / viz_rate_hz.clamp(0.1, 100.0)) as u64;
        let thread = std::thread::Builder::new()
            .name("edan-recorder".into())
            .spawn(move || write_loop(file, p, format, info, rx, pool_tx, viz_period_ns, world, live))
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
pub fn transforms(r: &TickRecord, world_odom: [f64; 3], camera: Option<&[f64; 16]>) -> Vec<Tf> {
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
        Tf { parent: "odom", child: "base_link", p: [s.chair_pose[0], s.chair_pose[1], 0.0], q: yaw(s.chair_pose[2]) },
        Tf { parent: "world", child: "odom", p: [world_odom[0], world_odom[1], 0.0], q: yaw(world_odom[2]) },
        Tf { parent: "base_link", child: "tcp", p: [s.ee_pose[0], s.ee_pose[1], s.ee_pose[2]], q: rv(&s.ee_pose[3..6]) },
        Tf { parent: "base_link", child: "tcp_target", p: [s.ee_target[0], s.ee_target[1], s.ee_target[2]], q: rv(&s.ee_target[3..6]) },
    ];
    if let Some(m) = camera {
        let (p, q) = pose_of(m);
        v.push(Tf { parent: "base_link", child: CAMERA_FRAME, p, q });
    }
    if let Some(g) = &r.truth {
        v.push(Tf { parent: "world", child: "base_link_true", p: [g.chair[0], g.chair[1], 0.0], q: yaw(g.chair[2]) });
    }
    v
}

/// How a recording encodes its channels.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Format {
    /// MCAP profile `edan`: the loop's messages and the images as CDR, `/tf` and `/scene`
    /// as Foxglove JSON (what Foxglove reads best).
    #[default]
    Edan,
    /// MCAP profile `ros2`, as rosbag2's MCAP storage writes it: every channel CDR with its
    /// ROS 2 definition (`/tf` as `tf2_msgs/msg/TFMessage`, `/scene` as
    /// `foxglove_msgs/msg/SceneUpdate`, the images as `sensor_msgs`, the rest `edan_msgs`,
    /// [`crate::ros2::edan_msgs_package`]) and each channel's QoS, so `ros2 bag` and
    /// rosbag2 readers open it. edan's own readers read both.
    Ros2,
}

/// Where a recorder's messages go.
#[derive(Default)]
pub struct Sink {
    /// The MCAP file, if any.
    pub path: Option<PathBuf>,
    /// The live view, if any (it serves the same channels, in the same format).
    pub live: Option<crate::live::Live>,
    /// The encoding.
    pub format: Format,
}

impl Sink {
    /// A file in the default format.
    pub fn file(path: &Path) -> Sink {
        Sink { path: Some(path.to_path_buf()), ..Default::default() }
    }
    /// Whether anything is to be written or served.
    pub fn is_some(&self) -> bool {
        self.path.is_some() || self.live.is_some()
    }
}

/// Where the recorder's messages go: the MCAP file, the live view, or both.
struct Out {
    w: Option<mcap::Writer<File>>,
    live: Option<crate::live::Live>,
    ids: [u16; TOPICS.len()],
    seq: [u32; TOPICS.len()],
    path: PathBuf,
    /// Each channel's metadata (rosbag2's QoS in a ROS 2 recording).
    channel_meta: BTreeMap<String, String>,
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
                w.add_schema(schema_name, schema_encoding, schema).and_then(|sid| w.add_channel(sid, topic, encoding, &self.channel_meta));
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
    format: Format,
    info: RunInfo,
    rx: Receiver<Item>,
    pool: SyncSender<Box<DepthImage>>,
    viz_period_ns: u64,
    world: Option<Box<dyn WorldView>>,
    live: Option<crate::live::Live>,
) -> Result<RecordSummary, RecordError> {
    let e = |x: mcap::McapError| RecordError::Write { path: path.display().to_string(), what: x.to_string() };
    let ros = format == Format::Ros2;
    let opts = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Lz4))
        .chunk_size(Some(256 * 1024))
        .profile(if ros { "ros2" } else { "edan" })
        .library(concat!("edan ", env!("CARGO_PKG_VERSION")));
    let w = match file {
        Some(f) => {
            let mut w = opts.create(f).map_err(e)?;
            w.write_metadata(&mcap::records::Metadata { name: "edan".into(), metadata: info.to_map() }).map_err(e)?;
            Some(w)
        }
        None => None,
    };
    let mut channel_meta = BTreeMap::new();
    if ros {
        channel_meta.insert("offered_qos_profiles".to_string(), ros2::QOS_PROFILES.to_string());
    }
    let mut out = Out { w, live, ids: [0; TOPICS.len()], seq: [0; TOPICS.len()], path: path.clone(), channel_meta };
    out.cdr(0, SensorFrame_TYPE, &cdr::schema::<SensorFrame>())?;
    out.cdr(1, <InputFrame as Fields>::TYPE, &cdr::schema::<InputFrame>())?;
    out.cdr(2, <EventFrame as Fields>::TYPE, &cdr::schema::<EventFrame>())?;
    out.cdr(3, <CommandFrame as Fields>::TYPE, &cdr::schema::<CommandFrame>())?;
    out.cdr(4, <RobotState as Fields>::TYPE, &cdr::schema::<RobotState>())?;
    out.cdr(5, <GroundTruth as Fields>::TYPE, &cdr::schema::<GroundTruth>())?;
    out.cdr(6, <LoopStats as Fields>::TYPE, &cdr::schema::<LoopStats>())?;
    if ros {
        out.cdr(7, "tf2_msgs/msg/TFMessage", ros2::TF_SCHEMA)?;
        out.cdr(8, "foxglove_msgs/msg/SceneUpdate", ros2::SCENE_SCHEMA)?;
    } else {
        out.channel(7, "json", "foxglove.FrameTransforms", "jsonschema", crate::viz::schema::frame_transforms().as_bytes())?;
        out.channel(8, "json", "foxglove.SceneUpdate", "jsonschema", crate::viz::schema::scene_update().as_bytes())?;
    }
    out.cdr(9, "sensor_msgs/msg/Image", ros2::IMAGE_SCHEMA)?;
    out.cdr(10, <DoorMsg as Fields>::TYPE, &cdr::schema::<DoorMsg>())?;
    out.cdr(11, "sensor_msgs/msg/CameraInfo", ros2::CAMERA_INFO_SCHEMA)?;
    let mut entities: Vec<Entity> = Vec::new();
    let mut viz = crate::viz::Viz::new(&info, world);
    let mut world_odom = None;
    let mut camera: Option<[f64; 16]> = None;
    let mut summary = RecordSummary { path: path.clone(), ..Default::default() };
    let mut buf = Vec::with_capacity(1024);
    let mut next_viz = 0u64;
    for item in rx {
        match item {
            Item::Depth(img) => {
                ros2::encode_depth(&img, &mut buf);
                out.put(9, img.stamp.time_ns, &buf)?;
                ros2::encode_camera_info(&img, &mut buf);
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
                    let tfs = transforms(&r, world_odom, camera.as_ref());
                    viz.scene(&r, &mut entities);
                    if ros {
                        ros2::encode_tf(t, &tfs, &mut buf);
                        out.put(7, t, &buf)?;
                        ros2::encode_scene(t, &entities, &mut buf);
                        out.put(8, t, &buf)?;
                    } else {
                        out.put(7, t, crate::viz::tf_json(t, &tfs).as_bytes())?;
                        out.put(8, t, crate::viz::scene_json(t, &entities).as_bytes())?;
                    }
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
