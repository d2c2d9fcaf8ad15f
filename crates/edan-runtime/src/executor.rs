//! One tick in the fixed order of DESIGN.md — read, estimate and control (the controller),
//! write, record, advance — shared by the scenario runner, the daemon and its lockstep and
//! wall-clock modes, so they all run exactly the same code.

use crate::backend::Backend;
use crate::controller::Controller;
use crate::messages::*;
use crate::record::{Recorder, TickRecord};
use edan_hw::{CommandFrame, InputFrame, SensorFrame};

/// The executor's state.
pub struct Executor {
    /// The controller.
    pub ctl: Controller,
    /// The backend.
    pub backend: Box<dyn Backend>,
    /// The recorder, when recording.
    pub recorder: Option<Recorder>,
    /// Loop statistics.
    pub stats: LoopStats,
    /// The last sensor frame.
    pub sensor: SensorFrame,
    /// The input frame the last tick used.
    pub input: InputFrame,
    /// The last command.
    pub command: CommandFrame,
    /// The last tick's record.
    pub last: TickRecord,
}

impl Executor {
    /// An executor over `ctl` and `backend`.
    pub fn new(ctl: Controller, backend: Box<dyn Backend>, recorder: Option<Recorder>) -> Executor {
        Executor {
            ctl,
            backend,
            recorder,
            stats: LoopStats::default(),
            sensor: SensorFrame::default(),
            input: InputFrame::default(),
            command: CommandFrame::default(),
            last: TickRecord::default(),
        }
    }

    /// Run one tick with the events taken at its boundary. `input` replaces the backend's
    /// own input device when given (the daemon's teleop input). Returns the tick's work
    /// duration in ns (read to write).
    pub fn tick(&mut self, events: &mut EventFrame, input: Option<&InputFrame>) -> Result<u64, String> {
        let t0 = std::time::Instant::now();
        let mut dev_input = InputFrame::default();
        self.backend.read(&mut self.sensor, &mut dev_input)?;
        self.input = match input {
            Some(i) => InputFrame { stamp: self.sensor.stamp, ..*i },
            None => dev_input,
        };
        events.stamp = self.sensor.stamp;
        self.command = *self.ctl.tick(&self.sensor, &self.input, events);
        self.backend.write(&self.command)?;
        let ns = t0.elapsed().as_nanos() as u64;
        let s = &mut self.stats;
        s.stamp = self.sensor.stamp;
        s.ticks += 1;
        s.last_ns = ns;
        s.max_ns = s.max_ns.max(ns);
        let truth = self.backend.ground_truth();
        self.last = TickRecord {
            sensor: self.sensor,
            input: self.input,
            events: *events,
            command: self.command,
            state: self.ctl.state,
            truth,
            stats: if self.sensor.stamp.tick % 100 == 0 { Some(self.stats) } else { None },
        };
        if let Some(r) = self.recorder.as_mut() {
            r.push(&self.last);
            self.stats.record_drops = r.drops;
        }
        self.backend.step();
        Ok(ns)
    }
}
