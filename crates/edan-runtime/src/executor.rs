//! One tick in its fixed order — read, estimate and control (the controller),
//! write, record, advance — shared by the scenario runner and the daemon in both clocks,
//! so they all run exactly the same code, on any [`Backend`].

use crate::backend::{Backend, BackendError};
use crate::controller::Controller;
use crate::messages::*;
use crate::perception::Perception;
use crate::record::{Recorder, TickRecord};
use edan_hw::{CommandFrame, DepthImage, GroundTruth, InputFrame, SensorFrame};

/// How the caller that built a backend reads its ground truth for the recording (a
/// simulator's state; motion capture on a test rig). The controller never sees it.
pub type TruthFn<B> = fn(&B) -> Option<GroundTruth>;

/// The executor's state.
pub struct Executor<B: Backend> {
    /// The controller.
    pub ctl: Controller,
    /// The backend.
    pub backend: B,
    /// Where the recording's ground truth comes from, if anywhere.
    pub truth: Option<TruthFn<B>>,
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
    /// Door perception.
    pub perception: Perception,
    /// Whether the executor reads the camera itself when perception wants an image (the
    /// daemon, which publishes every image, offers them instead).
    pub reads_camera: bool,
    /// Backend reads and writes that failed, and the last error.
    pub backend_errors: (u64, String),
    depth: Option<Box<DepthImage>>,
}

impl<B: Backend> Executor<B> {
    /// An executor over `ctl` and `backend`, perception inline.
    pub fn new(ctl: Controller, backend: B, recorder: Option<Recorder>) -> Executor<B> {
        Executor {
            ctl,
            backend,
            truth: None,
            recorder,
            stats: LoopStats::default(),
            sensor: SensorFrame::default(),
            input: InputFrame::default(),
            command: CommandFrame::default(),
            last: TickRecord::default(),
            perception: Perception::inline(Default::default()),
            reads_camera: true,
            backend_errors: (0, String::new()),
            depth: Some(DepthImage::boxed()),
        }
    }

    /// The tick the backend is at (the next sensor frame's stamp).
    pub fn backend_tick(&self) -> u64 {
        self.stats.ticks
    }

    fn count(&mut self, e: BackendError) {
        self.backend_errors.0 += 1;
        self.backend_errors.1 = e.to_string();
    }

    /// Run one tick with the events taken at its boundary. `input` replaces the backend's
    /// own input device when given (the daemon's teleop input). Returns the tick's work
    /// duration in ns (read to write).
    pub fn tick(&mut self, events: &mut EventFrame, input: Option<&InputFrame>) -> u64 {
        let t0 = std::time::Instant::now();
        self.perception.poll(&self.ctl);
        let mut dev_input = InputFrame::default();
        if let Err(e) = self.backend.read(&mut self.sensor, &mut dev_input) {
            // The backend went silent or broke: the controller runs on the last frame, whose
            // stamps do not advance, so the supervisor latches `Stale(Sensors)` within
            // `sensor_timeout_ticks` and commands the safe state; the daemon stays up.
            self.count(e);
            dev_input = InputFrame::default();
            // The tick itself advances (the devices' own stamps do not).
            let period_ns = (self.ctl.hw.dt * 1e9).round() as u64;
            self.sensor.stamp = edan_hw::Stamp::at_tick(self.ctl.state.stamp.tick + 1, period_ns);
        }
        self.input = match input {
            Some(i) => InputFrame { stamp: self.sensor.stamp, ..*i },
            None => dev_input,
        };
        events.stamp = self.sensor.stamp;
        let door = self.perception.take().map(|d| {
            self.ctl.set_door(&d);
            DoorMsg::from_detection(self.sensor.stamp, &d)
        });
        self.command = *self.ctl.tick(&self.sensor, &self.input, events);
        if let Err(e) = self.backend.write(&self.command) {
            self.count(e);
        }
        let ns = t0.elapsed().as_nanos() as u64;
        let s = &mut self.stats;
        s.stamp = self.sensor.stamp;
        s.ticks += 1;
        s.last_ns = ns;
        s.max_ns = s.max_ns.max(ns);
        let truth = self.truth.and_then(|f| f(&self.backend));
        self.last = TickRecord {
            sensor: self.sensor,
            input: self.input,
            events: *events,
            command: self.command,
            state: self.ctl.state,
            truth,
            stats: if self.sensor.stamp.tick % 100 == 0 { Some(self.stats) } else { None },
            door,
        };
        if let Some(r) = self.recorder.as_mut() {
            r.push(&self.last);
            self.stats.record_drops = r.drops;
        }
        self.backend.step();
        if self.reads_camera && self.perception.wants_image(&self.ctl) && self.backend.depth_ready() {
            if let Some(mut img) = self.depth.take() {
                match self.backend.read_depth(&mut img) {
                    Ok(true) => {
                        self.perception.offer(&self.ctl, &img);
                        // The images perception was given are recorded (`/depth`): what the
                        // robot saw when it found the door.
                        if let Some(r) = self.recorder.as_mut() {
                            r.push_depth(&img);
                        }
                    }
                    Ok(false) => {}
                    Err(e) => self.count(e),
                }
                self.depth = Some(img);
            }
        }
        ns
    }
}
