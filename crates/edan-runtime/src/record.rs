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
pub const TOPICS: [&str; 11] =
    ["/sensor", "/input", "/events", "/command", "/state", "/ground_truth", "/loop", "/tf", "/scene", "/depth", "/door"];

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
        let file = File::create(path).map_err(|source| RecordError::Create { path: path.display().to_string(), source })?;
        let (tx, rx) = sync_channel::<Item>(queue);
        // Depth-image buffers, allocated once, cycling control thread → recorder → pool.
        let (pool_tx, pool) = sync_channel::<Box<DepthImage>>(DEPTH_POOL);
        for _ in 0..DEPTH_POOL {
            let _ = pool_tx.send(DepthImage::boxed()); // capacity DEPTH_POOL: never full here
        }
        let pool_ret = pool_tx.clone();
        let info = info.clone();
        let p = path.to_path_buf();
        let viz_period_ns = (1e9 / viz_rate_hz.clamp(0.1, 100.0)) as u64;
        let thread = std::thread::Builder::new()
            .name("edan-recorder".into())
            .spawn(move || write_loop(file, p, info, rx, pool_tx, viz_period_ns, world))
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

fn tf_json(t_ns: u64, r: &TickRecord) -> String {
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
        tr("base_link", "tcp", [s.ee_pose[0], s.ee_pose[1], s.ee_pose[2]], rv(&s.ee_pose[3..6])),
        tr("base_link", "tcp_target", [s.ee_target[0], s.ee_target[1], s.ee_target[2]], rv(&s.ee_target[3..6])),
    ];
    if let Some(g) = &r.truth {
        v.push(tr("world", "base_link_true", [g.chair[0], g.chair[1], 0.0], yaw(g.chair[2])));
    }
    format!(r#"{{"transforms":[{}]}}"#, v.join(","))
}

/// JSON schema of foxglove.FrameTransforms (the subset written).
const FRAME_TRANSFORMS_SCHEMA: &str = r#"{"title":"foxglove.FrameTransforms","type":"object","properties":{"transforms":{"type":"array","items":{"type":"object","properties":{"timestamp":{"type":"object","properties":{"sec":{"type":"integer"},"nsec":{"type":"integer"}}},"parent_frame_id":{"type":"string"},"child_frame_id":{"type":"string"},"translation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"}}},"rotation":{"type":"object","properties":{"x":{"type":"number"},"y":{"type":"number"},"z":{"type":"number"},"w":{"type":"number"}}}}}}}}"#;

/// The `.msg` schema of a recorded depth image.
pub const DEPTH_SCHEMA: &str =
    "uint64 tick\nuint64 time_ns\nuint32 width\nuint32 height\nfloat64[4] intrinsics\nfloat64[16] x_camera_in_chair\nfloat32[] depth_m\n";

/// CDR of a depth image (`DEPTH_SCHEMA`).
pub fn encode_depth(img: &DepthImage, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&[0, 1, 0, 0]);
    out.extend_from_slice(&img.stamp.tick.to_le_bytes());
    out.extend_from_slice(&img.stamp.time_ns.to_le_bytes());
    out.extend_from_slice(&img.width.to_le_bytes());
    out.extend_from_slice(&img.height.to_le_bytes());
    let k = img.intrinsics;
    for v in [k.fx, k.fy, k.cx, k.cy].iter().chain(img.x_camera_in_chair.iter()) {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let n = (img.width as usize * img.height as usize).min(img.depth_m.len());
    out.extend_from_slice(&(n as u32).to_le_bytes());
    for z in &img.depth_m[..n] {
        out.extend_from_slice(&z.to_le_bytes());
    }
}

fn write_loop(
    file: File,
    path: PathBuf,
    info: RunInfo,
    rx: Receiver<Item>,
    pool: SyncSender<Box<DepthImage>>,
    viz_period_ns: u64,
    world: Option<Box<dyn WorldView>>,
) -> Result<RecordSummary, RecordError> {
    let e = |x: mcap::McapError| RecordError::Write { path: path.display().to_string(), what: x.to_string() };
    let opts = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Lz4))
        .chunk_size(Some(256 * 1024))
        .profile("edan")
        .library(concat!("edan ", env!("CARGO_PKG_VERSION")));
    let mut w = opts.create(file).map_err(e)?;
    w.write_metadata(&mcap::records::Metadata { name: "edan".into(), metadata: info.to_map() }).map_err(e)?;
    let meta = BTreeMap::new();
    let chan = |w: &mut mcap::Writer<File>, topic: &str, name: &str, schema: &str| -> Result<u16, RecordError> {
        let sid = w.add_schema(name, "ros2msg", schema.as_bytes()).map_err(e)?;
        w.add_channel(sid, topic, "cdr", &meta).map_err(e)
    };
    let c_sensor = chan(&mut w, "/sensor", SensorFrame_TYPE, &cdr::schema::<SensorFrame>())?;
    let c_input = chan(&mut w, "/input", <InputFrame as Fields>::TYPE, &cdr::schema::<InputFrame>())?;
    let c_events = chan(&mut w, "/events", <EventFrame as Fields>::TYPE, &cdr::schema::<EventFrame>())?;
    let c_command = chan(&mut w, "/command", <CommandFrame as Fields>::TYPE, &cdr::schema::<CommandFrame>())?;
    let c_state = chan(&mut w, "/state", <RobotState as Fields>::TYPE, &cdr::schema::<RobotState>())?;
    let c_truth = chan(&mut w, "/ground_truth", <GroundTruth as Fields>::TYPE, &cdr::schema::<GroundTruth>())?;
    let c_loop = chan(&mut w, "/loop", <LoopStats as Fields>::TYPE, &cdr::schema::<LoopStats>())?;
    let sid = w.add_schema("foxglove.FrameTransforms", "jsonschema", FRAME_TRANSFORMS_SCHEMA.as_bytes()).map_err(e)?;
    let c_tf = w.add_channel(sid, "/tf", "json", &meta).map_err(e)?;
    let sid = w.add_schema("foxglove.SceneUpdate", "jsonschema", crate::viz::SCENE_UPDATE_SCHEMA.as_bytes()).map_err(e)?;
    let c_scene = w.add_channel(sid, "/scene", "json", &meta).map_err(e)?;
    let c_depth = chan(&mut w, "/depth", "edan_msgs/msg/DepthImage", DEPTH_SCHEMA)?;
    let c_door = chan(&mut w, "/door", <DoorMsg as Fields>::TYPE, &cdr::schema::<DoorMsg>())?;
    let mut viz = crate::viz::Viz::new(&info, world);
    let mut seq = [0u32; 11];
    let mut summary = RecordSummary { path: path.clone(), ..Default::default() };
    let mut buf = Vec::with_capacity(1024);
    let put = |w: &mut mcap::Writer<File>, ch: u16, idx: usize, t: u64, data: &[u8], seq: &mut [u32; 11]| -> Result<(), RecordError> {
        seq[idx] = seq[idx].wrapping_add(1);
        w.write_to_known_channel(&mcap::records::MessageHeader { channel_id: ch, sequence: seq[idx], log_time: t, publish_time: t }, data)
            .map_err(e)
    };
    let mut next_viz = 0u64;
    for item in rx {
        match item {
            Item::Depth(img) => {
                encode_depth(&img, &mut buf);
                put(&mut w, c_depth, 9, img.stamp.time_ns, &buf, &mut seq)?;
                let _ = pool.try_send(img);
            }
            Item::Tick(r) => {
                let t = r.sensor.stamp.time_ns;
                cdr::encode(&r.sensor, &mut buf);
                put(&mut w, c_sensor, 0, t, &buf, &mut seq)?;
                cdr::encode(&r.input, &mut buf);
                put(&mut w, c_input, 1, t, &buf, &mut seq)?;
                if r.events.count > 0 {
                    cdr::encode(&r.events, &mut buf);
                    put(&mut w, c_events, 2, t, &buf, &mut seq)?;
                }
                cdr::encode(&r.command, &mut buf);
                put(&mut w, c_command, 3, t, &buf, &mut seq)?;
                cdr::encode(&r.state, &mut buf);
                put(&mut w, c_state, 4, t, &buf, &mut seq)?;
                if let Some(g) = &r.truth {
                    cdr::encode(g, &mut buf);
                    put(&mut w, c_truth, 5, t, &buf, &mut seq)?;
                }
                if let Some(s) = &r.stats {
                    cdr::encode(s, &mut buf);
                    put(&mut w, c_loop, 6, t, &buf, &mut seq)?;
                }
                if let Some(d) = &r.door {
                    cdr::encode(d, &mut buf);
                    put(&mut w, c_door, 10, t, &buf, &mut seq)?;
                }
                summary.ticks += 1;
                if t >= next_viz {
                    next_viz = t + viz_period_ns;
                    put(&mut w, c_tf, 7, t, tf_json(t, &r).as_bytes(), &mut seq)?;
                    put(&mut w, c_scene, 8, t, viz.scene_update(t, &r).as_bytes(), &mut seq)?;
                }
            }
        }
    }
    w.finish().map_err(e)?;
    for (k, topic) in TOPICS.iter().enumerate() {
        summary.messages.insert(topic.to_string(), seq[k] as u64);
    }
    Ok(summary)
}

#[allow(non_upper_case_globals)]
const SensorFrame_TYPE: &str = <SensorFrame as Fields>::TYPE;
