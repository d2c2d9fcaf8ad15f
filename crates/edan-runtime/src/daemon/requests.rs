//! What the daemon takes at a tick boundary, in one place: the CLI's signed requests
//! (each answered at once with a typed reply: accepted, or rejected with the reason) and
//! the teleop input (signed frames; the deadman zeroes it `deadman_ms` after the last).

use crate::access::Verifier;
use crate::controller::Controller;
use crate::messages::*;
use edan_hw::InputFrame;
use iceoryx2::port::server::Server;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

/// Why the daemon is stopping, once it is.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Shutdown {
    /// Whether the daemon stops after this tick.
    pub now: bool,
    /// Why ("max ticks reached" until something else says).
    pub reason: String,
}

/// The daemon's inbox: requests and teleop input.
pub struct Inbox {
    /// The CLI's request-response server.
    pub server: Server<ipc::Service, ControlRequest, (), ControlReply, ()>,
    /// Teleop frames.
    pub input: Subscriber<ipc::Service, TeleopFrame, ()>,
    /// Checks every request and frame against the daemon's key.
    pub verifier: Verifier,
    teleop: InputFrame,
    last_teleop_tick: Option<u64>,
    deadman_ticks: u64,
}

impl Inbox {
    /// An inbox whose deadman fires `deadman_ticks` after the last teleop frame.
    pub fn new(
        server: Server<ipc::Service, ControlRequest, (), ControlReply, ()>,
        input: Subscriber<ipc::Service, TeleopFrame, ()>,
        verifier: Verifier,
        deadman_ticks: u64,
    ) -> Inbox {
        Inbox { server, input, verifier, teleop: InputFrame::default(), last_teleop_tick: None, deadman_ticks }
    }

    /// Answer every waiting request; accepted events go into `events` for tick `tick`.
    /// A shutdown request sets `shutdown`; `refused` counts the refused signatures.
    pub fn take_requests(&mut self, ctl: &Controller, tick: u64, events: &mut EventFrame, shutdown: &mut Shutdown, refused: &mut u64) {
        let mut estop_queued = false;
        while let Ok(Some(req)) = self.server.receive() {
            let p = req.payload();
            if let Err(why) = self.verifier.check(p.nonce, &p.mac, &p.signed_bytes()) {
                *refused = self.verifier.refused;
                let _ = req.send_copy(ControlReply::rejected(tick, why.text()));
                continue;
            }
            let mut e = p.event;
            let kind = EventKind::from_u8(e.kind);
            // A task start by name: the code of the configured task of that name.
            let mut unknown_task = false;
            if kind == Some(EventKind::TaskStart) {
                if let Some(name) = p.task_name() {
                    match ctl.task_names().position(|n| n == name) {
                        Some(i) => e.arg = i as u8 + 1,
                        None => unknown_task = true,
                    }
                }
            }
            let reply = if shutdown.now {
                ControlReply::rejected(tick, "the daemon is shutting down")
            } else if kind == Some(EventKind::None) {
                ControlReply::accepted(tick) // a ping
            } else if unknown_task {
                ControlReply::rejected(tick, "no task of that name is configured (daemon.tasks in the configuration)")
            } else if estop_queued && !matches!(kind, Some(EventKind::Estop) | Some(EventKind::Shutdown)) {
                ControlReply::rejected(tick, "the emergency stop is latched: `edan reset` releases it")
            } else {
                match ctl.validate(&e) {
                    Err(why) => ControlReply::rejected(tick, why),
                    Ok(()) if kind == Some(EventKind::Shutdown) => {
                        shutdown.now = true;
                        shutdown.reason = "shutdown requested".into();
                        ControlReply::accepted(tick)
                    }
                    Ok(()) => {
                        if events.push(e) {
                            estop_queued |= kind == Some(EventKind::Estop);
                            ControlReply::accepted(tick)
                        } else {
                            ControlReply::rejected(tick, "too many requests in one tick: try again")
                        }
                    }
                }
            };
            let _ = req.send_copy(reply);
        }
    }

    /// The teleop input for tick `tick`: the last signed frame, zeroed by the deadman.
    pub fn take_input(&mut self, tick: u64, refused: &mut u64) -> InputFrame {
        while let Ok(Some(s)) = self.input.receive() {
            let t = s.payload();
            if self.verifier.check(t.nonce, &t.mac, &t.signed_bytes()).is_ok() {
                self.teleop = t.frame;
                self.last_teleop_tick = Some(tick);
            }
            *refused = self.verifier.refused;
        }
        // Deadman: no teleop input for deadman_ms means zero velocity.
        let fresh = self.last_teleop_tick.is_some_and(|t| tick - t <= self.deadman_ticks);
        InputFrame {
            axes: if fresh && self.teleop.valid != 0 { self.teleop.axes } else { [0.0; 3] },
            source: self.teleop.source,
            valid: 1,
            ..Default::default()
        }
    }
}
