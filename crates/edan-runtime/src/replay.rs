//! Reading recordings back: every channel decoded into per-tick arrays; `verify` feeds the
//! recorded sensor frames, inputs and events through a fresh controller built from the
//! recorded configuration, hardware description and URDF, and compares every command and
//! state bit for bit. Nothing here needs the backend the run had: a recording from the
//! real robot verifies like a simulated one.

use crate::cdr::{self, Fields, Visitor};
use crate::config::EdanConfig;
use crate::controller::Controller;
use crate::error::{Error, Result};
use crate::messages::*;
use crate::record::RunInfo;
use edan_hw::{CommandFrame, GroundTruth, InputFrame, SensorFrame};
use std::collections::BTreeMap;
use std::path::Path;

/// A recording, decoded.
#[derive(Clone, Debug, Default)]
pub struct Recording {
    /// What the run was.
    pub info: RunInfo,
    /// Sensor frames, in tick order.
    pub sensor: Vec<SensorFrame>,
    /// Input frames.
    pub input: Vec<InputFrame>,
    /// Commands.
    pub command: Vec<CommandFrame>,
    /// States.
    pub state: Vec<RobotState>,
    /// Ground truth (simulation).
    pub truth: Vec<GroundTruth>,
    /// Loop statistics (10 Hz).
    pub stats: Vec<LoopStats>,
    /// Events by tick.
    pub events: BTreeMap<u64, EventFrame>,
    /// Door detections by the tick that took them.
    pub door: BTreeMap<u64, DoorMsg>,
    /// Messages per topic.
    pub counts: BTreeMap<String, u64>,
    /// Why reading stopped early (a truncated file: a daemon killed mid-run).
    pub truncated: Option<String>,
    /// Whether the file has its summary (a clean stop).
    pub finished: bool,
}

fn bad(path: &str, what: String) -> Error {
    Error::Recording { path: path.into(), what }
}

fn decode_into<T: Fields>(v: &mut Vec<T>, data: &[u8], p: &str, topic: &str, seq: u32) -> Result<()> {
    v.push(cdr::decode::<T>(data).map_err(|e| bad(p, format!("{topic} message {seq}: {e}")))?);
    Ok(())
}

/// Largest record or chunk this reader buffers or decompresses (the recorder's chunks are
/// far smaller): a damaged size field cannot make it allocate more.
const RECORD_MAX: usize = 64 << 20;

/// Read a recording. A file cut short (the daemon killed) reads up to its last complete
/// chunk, with `truncated` saying so; a file that is not MCAP at all is an error.
pub fn read(path: &Path) -> Result<Recording> {
    let p = path.display().to_string();
    let buf = std::fs::read(path).map_err(|source| Error::Io { path: p.clone(), source })?;
    read_bytes(&buf, &p)
}

/// [`read`] on the bytes of a file called `p` (for messages).
pub fn read_bytes(buf: &[u8], p: &str) -> Result<Recording> {
    if buf.len() < 8 || &buf[..8] != mcap::MAGIC {
        return Err(bad(p, "not an MCAP file (bad magic)".into()));
    }
    let mut rec = Recording { finished: mcap::read::footer(buf).is_ok(), ..Default::default() };
    // One linear pass with mcap's sans-io reader, told not to trust the file: records and
    // chunks bounded by RECORD_MAX, every chunk decompressed and checked against its CRC
    // before any of its records is used. (The crate's MessageStream trusts declared sizes:
    // a damaged one makes it try to allocate petabytes and abort — found by the fuzz test.)
    use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};
    let opts =
        LinearReaderOptions::default().with_prevalidate_chunk_crcs(true).with_record_length_limit(RECORD_MAX).with_skip_end_magic(true);
    let mut reader = LinearReader::new_with_options(opts);
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut fed = 0;
    while let Some(ev) = reader.next_event() {
        let (opcode, data) = match ev {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(buf.len() - fed);
                reader.insert(n).copy_from_slice(&buf[fed..fed + n]);
                reader.notify_read(n);
                fed += n;
                continue;
            }
            Ok(LinearReadEvent::Record { opcode, data }) => (opcode, data),
            Err(e) => {
                rec.truncated = Some(format!("{p}: reading stopped at a damaged or incomplete record near byte {fed}: {e}"));
                break;
            }
        };
        let record = match mcap::read::parse_record(opcode, data) {
            Ok(r) => r,
            Err(e) => {
                rec.truncated = Some(format!("{p}: reading stopped at a damaged record near byte {fed}: {e}"));
                break;
            }
        };
        let (channel, seq, d) = match record {
            mcap::records::Record::Metadata(m) if m.name == "edan" => {
                rec.info = RunInfo::from_map(&m.metadata);
                continue;
            }
            mcap::records::Record::Channel(c) => {
                topics.insert(c.id, c.topic.clone());
                continue;
            }
            mcap::records::Record::Message { header, data } => (header.channel_id, header.sequence, data),
            _ => continue,
        };
        let Some(topic) = topics.get(&channel).map(|t| t.as_str()) else {
            rec.truncated = Some(format!("{p}: a message on channel {channel}, which was never announced"));
            break;
        };
        match rec.counts.get_mut(topic) {
            Some(c) => *c += 1,
            None => {
                rec.counts.insert(topic.to_string(), 1);
            }
        }
        let (d, s) = (&d[..], seq);
        match topic {
            "/sensor" => decode_into(&mut rec.sensor, d, p, topic, s)?,
            "/input" => decode_into(&mut rec.input, d, p, topic, s)?,
            "/command" => decode_into(&mut rec.command, d, p, topic, s)?,
            "/state" => decode_into(&mut rec.state, d, p, topic, s)?,
            "/ground_truth" => decode_into(&mut rec.truth, d, p, topic, s)?,
            "/loop" => decode_into(&mut rec.stats, d, p, topic, s)?,
            "/events" => {
                let e = cdr::decode::<EventFrame>(d).map_err(|e| bad(p, format!("{topic} message {s}: {e}")))?;
                rec.events.insert(e.stamp.tick, e);
            }
            "/door" => {
                let e = cdr::decode::<DoorMsg>(d).map_err(|e| bad(p, format!("{topic} message {s}: {e}")))?;
                rec.door.insert(e.stamp.tick, e);
            }
            _ => {}
        }
    }
    if rec.truncated.is_none() && !rec.finished {
        rec.truncated = Some(format!("{p}: the file has no summary (the recorder did not finish)"));
    }
    Ok(rec)
}

fn flatten<T: Fields>(m: &T) -> Vec<(String, u64, bool)> {
    struct F(Vec<(String, u64, bool)>);
    impl Visitor for F {
        fn u8(&mut self, n: &str, x: &mut u8) {
            self.0.push((n.into(), *x as u64, false))
        }
        fn u32(&mut self, n: &str, x: &mut u32) {
            self.0.push((n.into(), *x as u64, false))
        }
        fn u64(&mut self, n: &str, x: &mut u64) {
            self.0.push((n.into(), *x, false))
        }
        fn f64(&mut self, n: &str, x: &mut f64) {
            self.0.push((n.into(), x.to_bits(), true))
        }
        fn f64s(&mut self, n: &str, x: &mut [f64]) {
            for (i, v) in x.iter().enumerate() {
                self.0.push((format!("{n}[{i}]"), v.to_bits(), true))
            }
        }
        fn u32s(&mut self, n: &str, x: &mut [u32]) {
            for (i, v) in x.iter().enumerate() {
                self.0.push((format!("{n}[{i}]"), *v as u64, false))
            }
        }
        fn u8s(&mut self, n: &str, x: &mut [u8]) {
            for (i, v) in x.iter().enumerate() {
                self.0.push((format!("{n}[{i}]"), *v as u64, false))
            }
        }
    }
    let mut f = F(Vec::new());
    let mut c = *m;
    c.visit(&mut f);
    f.0
}

/// The first difference (bitwise) between two messages: (field, recorded, replayed), the
/// values printed exactly.
pub fn first_difference<T: Fields>(recorded: &T, replayed: &T) -> Option<(String, String, String)> {
    let show = |bits: u64, float: bool| if float { format!("{:?}", f64::from_bits(bits)) } else { bits.to_string() };
    flatten(recorded).into_iter().zip(flatten(replayed)).find(|(a, b)| a.1 != b.1).map(|(a, b)| (a.0, show(a.1, a.2), show(b.1, b.2)))
}

/// The first divergence replay found.
#[derive(Clone, Debug, PartialEq)]
pub struct Divergence {
    /// Tick.
    pub tick: u64,
    /// Channel.
    pub topic: String,
    /// Field.
    pub field: String,
    /// Recorded value.
    pub recorded: String,
    /// Replayed value.
    pub replayed: String,
}

/// The result of `verify`.
#[derive(Clone, Debug)]
pub struct VerifyReport {
    /// Ticks compared.
    pub ticks: u64,
    /// First divergence, if any.
    pub divergence: Option<Divergence>,
    /// Warning about a truncated file.
    pub truncated: Option<String>,
}

/// Rebuild the controller a recording ran with, from its metadata alone: the recorded
/// configuration (laws, hardware description, tasks) and URDF. A recording made before the
/// URDF was recorded (edan before issue 16) is refused with [`Error::Recording`] saying
/// so; `edan replay` converts such a file's metadata first (edan-scenario's `legacy`).
pub fn controller_for(info: &RunInfo) -> Result<Controller> {
    let name = "recorded metadata";
    if info.config_toml.is_empty() {
        return Err(bad(name, "the recording has no `edan` metadata (configuration): cannot rebuild its controller".into()));
    }
    if info.urdf.is_empty() {
        return Err(bad(
            name,
            "the recording carries no URDF (made before recordings carried the robot's description): convert it with `edan replay`, which upgrades such files".into(),
        ));
    }
    let mut cfg = EdanConfig::parse(&info.config_toml, "recorded configuration")?;
    cfg.set_recorded_tasks(info.tasks_toml.clone(), "recorded tasks")?;
    let urdf_name = if info.urdf_path.is_empty() { "recorded URDF".to_string() } else { format!("recorded URDF ({})", info.urdf_path) };
    Controller::from_config(&cfg, &info.urdf, &urdf_name)
}

/// Replay a recording through the same controller and compare every command and state.
pub fn verify(rec: &Recording) -> Result<VerifyReport> {
    verify_with(rec, controller_for(&rec.info)?)
}

/// [`verify`] with a controller built by the caller (a converted old recording's).
pub fn verify_with(rec: &Recording, mut ctl: Controller) -> Result<VerifyReport> {
    let n = rec.sensor.len().min(rec.input.len()).min(rec.command.len()).min(rec.state.len());
    for i in 0..n {
        let s = &rec.sensor[i];
        let tick = s.stamp.tick;
        let ev = rec.events.get(&tick).copied().unwrap_or(EventFrame { stamp: s.stamp, ..Default::default() });
        if let Some(d) = rec.door.get(&tick) {
            ctl.set_door(&d.detection());
        }
        let cmd = *ctl.tick(s, &rec.input[i], &ev);
        let diff = |topic: &str, d: Option<(String, String, String)>| {
            d.map(|(field, recorded, replayed)| Divergence { tick, topic: topic.into(), field, recorded, replayed })
        };
        if let Some(d) = diff("/command", first_difference(&rec.command[i], &cmd)) {
            return Ok(VerifyReport { ticks: i as u64, divergence: Some(d), truncated: rec.truncated.clone() });
        }
        if let Some(d) = diff("/state", first_difference(&rec.state[i], &ctl.state)) {
            return Ok(VerifyReport { ticks: i as u64, divergence: Some(d), truncated: rec.truncated.clone() });
        }
    }
    Ok(VerifyReport { ticks: n as u64, divergence: None, truncated: rec.truncated.clone() })
}
