//! The iceoryx2 services between the parts, namespaced per daemon instance: service names
//! `edan/<ns>/<topic>`, shared-memory files prefixed `edan_<ns>_`, so two daemons (or two
//! test runs) never cross. One daemon per namespace: a second one finds the first alive and
//! refuses; a killed daemon's stale resources are removed by the next start.

use crate::messages::*;
use edan_hw::{CommandFrame, InputFrame, SensorFrame};
use iceoryx2::node::NodeView;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory as PubSubFactory;
use std::fmt::Debug;

/// Name of the daemon's node (how a second daemon recognizes the first).
pub const DAEMON_NODE: &str = "edan-daemon";
/// Name of a separate simulator process's node.
pub const SIM_NODE: &str = "edan-sim";

/// Topics.
pub mod topic {
    /// Sensor frames (backend → daemon).
    pub const SENSOR: &str = "sensor";
    /// Commands (daemon → backend).
    pub const COMMAND: &str = "command";
    /// 3D input (teleop or an input driver → daemon).
    pub const INPUT: &str = "input";
    /// Robot state (daemon → status, every tick).
    pub const STATE: &str = "state";
    /// Loop statistics (daemon → status).
    pub const LOOP: &str = "loop";
    /// Ground truth (simulator → daemon's recorder).
    pub const TRUTH: &str = "ground_truth";
    /// Depth images (camera → daemon).
    pub const DEPTH: &str = "depth";
    /// CLI requests (request-response).
    pub const CONTROL: &str = "control";
    /// Lockstep handshake events.
    pub const TICK: &str = "tick";
}

/// An error talking to iceoryx2, with what was being done.
pub fn err(what: &str, e: impl Debug) -> crate::Error {
    crate::Error::Ipc { what: format!("iceoryx2: {what}"), cause: format!("{e:?}") }
}

/// The iceoryx2 configuration of namespace `ns`: iceoryx2's defaults (no config file is
/// searched), its tree in the user's runtime directory and the namespace's file prefix.
pub fn config(ns: &str) -> crate::Result<Config> {
    set_log_level(LogLevel::Error);
    let mut c = Config::default();
    // iceoryx2's tree in the user's runtime directory, and its shared-memory names (in the
    // machine-wide /dev/shm) marked with that directory: another user's daemon on the same
    // namespace is another set of services, and iceoryx2's owner-only files of one user never
    // stand in another's way.
    let dir = crate::access::runtime_dir();
    let root = dir.join("iceoryx2");
    let ipc = |cause: String| crate::Error::Ipc {
        what: format!("iceoryx2: runtime directory {} ({})", root.display(), crate::access::runtime_dir_origin()),
        cause,
    };
    std::fs::create_dir_all(&root).map_err(|e| ipc(e.to_string()))?;
    let root_str = root.to_str().ok_or_else(|| ipc("not UTF-8".into()))?;
    c.global.set_root_path(&Path::new(root_str.as_bytes()).map_err(|e| err(&format!("runtime directory {root_str}"), e))?);
    let tag = blake3::hash(root_str.as_bytes()).to_hex();
    c.global.prefix = FileName::new(format!("edan_{}_{ns}_", &tag[..8]).as_bytes()).map_err(|e| err(&format!("namespace {ns:?}"), e))?;
    Ok(c)
}

/// `edan/<ns>/<topic>`.
pub fn service_name(ns: &str, topic: &str) -> crate::Result<ServiceName> {
    ServiceName::new(&format!("edan/{ns}/{topic}")).map_err(|e| err("service name", e))
}

/// A node named `name` on namespace `ns` (signals are handled by the caller).
pub fn node(ns: &str, name: &str) -> crate::Result<Node<ipc::Service>> {
    NodeBuilder::new()
        .name(&NodeName::new(name).map_err(|e| err("node name", e))?)
        .config(&config(ns)?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| err("create node", e))
}

/// Alive nodes named `name` on `ns`: their process ids.
pub fn alive(ns: &str, name: &str) -> crate::Result<Vec<u32>> {
    alive_matching(ns, &|n| n == name)
}

/// Alive nodes whose name starts with `prefix`.
pub fn alive_prefix(ns: &str, prefix: &str) -> crate::Result<Vec<u32>> {
    alive_matching(ns, &|n| n.starts_with(prefix))
}

fn alive_matching(ns: &str, matches: &dyn Fn(&str) -> bool) -> crate::Result<Vec<u32>> {
    let cfg = config(ns)?;
    let mut pids = Vec::new();
    Node::<ipc::Service>::list(&cfg, |state| {
        if let NodeState::Alive(view) = &state {
            if let Some(d) = view.details() {
                if matches(d.name().as_str()) {
                    pids.push(d.process_id().value() as u32);
                }
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| err("list nodes", e))?;
    Ok(pids)
}

/// Remove what dead nodes of `ns` left behind; returns how many were cleaned.
pub fn cleanup_dead(ns: &str) -> crate::Result<usize> {
    let cfg = config(ns)?;
    let mut dead = Vec::new();
    Node::<ipc::Service>::list(&cfg, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| err("list nodes", e))?;
    let n = dead.len();
    for d in dead {
        let _ = d.try_remove_stale_resources();
    }
    Ok(n)
}

/// After the last node of `ns` is gone: remove dead nodes' leftovers and the namespace's
/// shared-memory files (iceoryx2 keeps a management segment per prefix). Does nothing while
/// any node of `ns` is alive.
pub fn cleanup_namespace(ns: &str) -> crate::Result<()> {
    cleanup_dead(ns)?;
    if !alive_matching(ns, &|_| true)?.is_empty() {
        return Ok(());
    }
    let prefix = format!("edan_{ns}_");
    if let Ok(rd) = std::fs::read_dir("/dev/shm") {
        for e in rd.flatten() {
            if e.file_name().to_string_lossy().starts_with(&prefix) {
                let _ = std::fs::remove_file(e.path());
            }
        }
    }
    Ok(())
}

/// Open or create the publish-subscribe service `topic` with the settings every party uses.
pub fn pubsub<T: ZeroCopySend + Debug + 'static>(
    node: &Node<ipc::Service>,
    ns: &str,
    t: &str,
) -> crate::Result<PubSubFactory<ipc::Service, T, ()>> {
    node.service_builder(&service_name(ns, t)?)
        .publish_subscribe::<T>()
        .history_size(1)
        .subscriber_max_buffer_size(64)
        .subscriber_max_borrowed_samples(4)
        .enable_safe_overflow(true)
        .max_publishers(4)
        .max_subscribers(16)
        .max_nodes(32)
        .open_or_create()
        .map_err(|e| err(&format!("service {t}"), e))
}

/// A publisher on `topic`.
pub fn publisher<T: ZeroCopySend + Debug + Copy + 'static>(
    node: &Node<ipc::Service>,
    ns: &str,
    t: &str,
) -> crate::Result<Publisher<ipc::Service, T, ()>> {
    pubsub::<T>(node, ns, t)?.publisher_builder().create().map_err(|e| err(&format!("publisher {t}"), e))
}

/// A subscriber on `topic`.
pub fn subscriber<T: ZeroCopySend + Debug + Copy + 'static>(
    node: &Node<ipc::Service>,
    ns: &str,
    t: &str,
) -> crate::Result<Subscriber<ipc::Service, T, ()>> {
    pubsub::<T>(node, ns, t)?.subscriber_builder().create().map_err(|e| err(&format!("subscriber {t}"), e))
}

/// The depth-image service: 1.2 MB samples, so a short buffer (the latest image is what
/// perception wants).
pub fn depth_service(node: &Node<ipc::Service>, ns: &str) -> crate::Result<PubSubFactory<ipc::Service, edan_hw::DepthImage, ()>> {
    node.service_builder(&service_name(ns, topic::DEPTH)?)
        .publish_subscribe::<edan_hw::DepthImage>()
        .history_size(1)
        .subscriber_max_buffer_size(2)
        .subscriber_max_borrowed_samples(2)
        .enable_safe_overflow(true)
        .max_publishers(2)
        .max_subscribers(4)
        .max_nodes(32)
        .open_or_create()
        .map_err(|e| err("service depth", e))
}

/// The request-response service of the CLI.
pub fn control_service(
    node: &Node<ipc::Service>,
    ns: &str,
) -> crate::Result<iceoryx2::service::port_factory::request_response::PortFactory<ipc::Service, ControlRequest, (), ControlReply, ()>> {
    node.service_builder(&service_name(ns, topic::CONTROL)?)
        .request_response::<ControlRequest, ControlReply>()
        .max_servers(1)
        .max_clients(16)
        .max_nodes(32)
        .max_active_requests_per_client(4)
        .open_or_create()
        .map_err(|e| err("service control", e))
}

/// The lockstep handshake event service.
pub fn tick_event(node: &Node<ipc::Service>, ns: &str) -> crate::Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>> {
    node.service_builder(&service_name(ns, topic::TICK)?)
        .event()
        .max_notifiers(4)
        .max_listeners(4)
        .max_nodes(32)
        .open_or_create()
        .map_err(|e| err("service tick", e))
}

/// Payload types whose sizes define the wire format (checked by a test).
pub fn payload_sizes() -> [(&'static str, usize); 8] {
    use std::mem::size_of;
    [
        ("SensorFrame", size_of::<SensorFrame>()),
        ("CommandFrame", size_of::<CommandFrame>()),
        ("InputFrame", size_of::<InputFrame>()),
        ("RobotState", size_of::<RobotState>()),
        ("LoopStats", size_of::<LoopStats>()),
        ("GroundTruth", size_of::<edan_hw::GroundTruth>()),
        ("ControlRequest", size_of::<ControlRequest>()),
        ("ControlReply", size_of::<ControlReply>()),
    ]
}
