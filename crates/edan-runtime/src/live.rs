//! The live view: Foxglove's WebSocket protocol (the `foxglove` crate's server, no TLS),
//! fed by the recorder thread with exactly the bytes it records, so a Foxglove client sees
//! the channels a recording has, with the same schemas, while the robot runs. Never touched
//! by the control thread: the recorder hands each message over, and the server's own
//! threads send it to subscribed clients (a slow client loses messages from its own
//! backlog; the recorder never waits for it). The server advertises no capabilities: a
//! client can watch, not publish, call services or set parameters (commands reach the robot
//! only as signed requests, `access`). It listens on 127.0.0.1 unless told otherwise.

use std::collections::BTreeMap;
use std::sync::Arc;

/// An error of the live view.
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    /// The address is not `HOST:PORT`.
    #[error("--foxglove {0:?}: expected HOST:PORT (e.g. 127.0.0.1:8765; port 0 picks a free one)")]
    Address(String),
    /// The server could not start (port in use, no permission).
    #[error("--foxglove {addr}: the live view's server could not start: {what}")]
    Start {
        /// The address.
        addr: String,
        /// The server's message.
        what: String,
    },
}

/// A running live-view server and its channels.
pub struct Live {
    ctx: Arc<foxglove::Context>,
    server: Option<foxglove::WebSocketServerHandle>,
    channels: BTreeMap<usize, Arc<foxglove::RawChannel>>,
    /// The address it listens on (the port chosen when 0 was asked for).
    pub addr: String,
}

/// The live view's address from `HOST:PORT`.
pub fn parse_addr(s: &str) -> Result<(String, u16), LiveError> {
    let (host, port) = s.rsplit_once(':').ok_or_else(|| LiveError::Address(s.into()))?;
    let port: u16 = port.parse().map_err(|_| LiveError::Address(s.into()))?;
    let host = host.trim_start_matches('[').trim_end_matches(']');
    if host.is_empty() {
        return Err(LiveError::Address(s.into()));
    }
    Ok((host.to_string(), port))
}

impl Live {
    /// Start serving on `addr` (`HOST:PORT`), in a context of its own (several daemons in one
    /// process, as the tests run them, do not share channels).
    pub fn start(addr: &str, name: &str) -> Result<Live, LiveError> {
        let (host, port) = parse_addr(addr)?;
        let ctx = foxglove::Context::new();
        let server = foxglove::WebSocketServer::new()
            .name(name)
            .bind(host.clone(), port)
            .context(&ctx)
            .start_blocking()
            .map_err(|e| LiveError::Start { addr: addr.into(), what: e.to_string() })?;
        let addr = format!("{host}:{}", server.port());
        Ok(Live { ctx, server: Some(server), channels: BTreeMap::new(), addr })
    }

    /// Advertise channel `idx` (the recorder's channel index) with its schema.
    pub fn channel(&mut self, idx: usize, topic: &str, encoding: &str, schema_name: &str, schema_encoding: &str, schema: &[u8]) {
        let ch = foxglove::ChannelBuilder::new(topic)
            .message_encoding(encoding)
            .schema(foxglove::Schema::new(schema_name, schema_encoding, schema.to_vec()))
            .context(&self.ctx)
            .build_raw();
        if let Ok(ch) = ch {
            self.channels.insert(idx, ch);
        }
    }

    /// Send a message of channel `idx` stamped `t_ns` to the clients subscribed to it.
    pub fn log(&self, idx: usize, t_ns: u64, data: &[u8]) {
        if let Some(ch) = self.channels.get(&idx).filter(|c| c.has_sinks()) {
            ch.log_with_meta(data, foxglove::PartialMetadata { log_time: Some(t_ns) });
        }
    }

    /// Clients connected now.
    pub fn clients(&self) -> usize {
        self.server.as_ref().map_or(0, |s| s.client_count())
    }
}

impl Drop for Live {
    fn drop(&mut self) {
        for ch in self.channels.values() {
            ch.close();
        }
        if let Some(s) = self.server.take() {
            let _ = s.stop();
        }
    }
}
