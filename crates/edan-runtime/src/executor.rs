//! One tick in the fixed order of DESIGN.md — read, estimate and control (the controller),
//! write, record, advance — shared by the scenario runner, the daemon and its lockstep and
//! wall-clock modes, so they all run exactly the same code.

use crate::backend::Backend;
use crate::controller::Controller;
use crate::messages::*;
use crate::record::{Recorder, TickRecord};
use edan_control::perception::{DoorDetection, PerceptionConfig, Pinhole, detect_door};
use edan_hw::{CommandFrame, DepthImage, InputFrame, SensorFrame};
use edan_model::Se3;
use nalgebra::{Matrix3, Vector3};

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
    /// Door perception's parameters.
    pub perception: PerceptionConfig,
    /// Whether the executor reads the camera itself when the controller wants a door
    /// detection (the daemon, which publishes every image, offers them instead).
    pub reads_camera: bool,
    /// Images perception found no door in, and the last reason.
    pub perception_failures: (u64, String),
    /// Backend reads and writes that failed, and the last error.
    pub backend_errors: (u64, String),
    depth: Option<Box<DepthImage>>,
    door_next: Option<DoorDetection>,
}

/// The camera pose K in C carried by an image.
pub fn camera_pose(img: &DepthImage) -> Se3 {
    let m = &img.x_camera_in_chair;
    Se3::new(Matrix3::from_fn(|r, c| m[c * 4 + r]), Vector3::new(m[12], m[13], m[14]))
}

/// Door perception on one image, with the intrinsics and camera pose it carries.
pub fn detect_in(img: &DepthImage, cfg: &PerceptionConfig) -> Result<DoorDetection, String> {
    let k = Pinhole { fx: img.intrinsics.fx, fy: img.intrinsics.fy, cx: img.intrinsics.cx, cy: img.intrinsics.cy };
    detect_door(&img.depth_m, img.width, img.height, &k, &camera_pose(img), cfg).map_err(|e| e.to_string())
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
            perception: PerceptionConfig::default(),
            reads_camera: true,
            perception_failures: (0, String::new()),
            backend_errors: (0, String::new()),
            depth: Some(DepthImage::boxed()),
            door_next: None,
        }
    }

    /// A detection made elsewhere (the daemon's perception thread in wall-clock mode): the
    /// next tick takes it.
    pub fn hand_over_door(&mut self, result: Result<DoorDetection, String>) {
        match result {
            Ok(d) => self.door_next = Some(d),
            Err(e) => {
                self.perception_failures.0 += 1;
                self.perception_failures.1 = e;
            }
        }
    }

    /// The detection waiting for the next tick, taken out (for callers that drive the
    /// controller themselves).
    pub fn take_door_detection(&mut self) -> Option<DoorDetection> {
        self.door_next.take()
    }

    /// A depth image taken after the last tick: when the controller waits for a door, run
    /// perception on it; the next tick takes the result.
    pub fn offer_depth(&mut self, img: &DepthImage) {
        if !self.ctl.wants_door() || self.door_next.is_some() {
            return;
        }
        let r = detect_in(img, &self.perception);
        self.hand_over_door(r);
    }

    /// Run one tick with the events taken at its boundary. `input` replaces the backend's
    /// own input device when given (the daemon's teleop input). Returns the tick's work
    /// duration in ns (read to write).
    pub fn tick(&mut self, events: &mut EventFrame, input: Option<&InputFrame>) -> Result<u64, String> {
        let t0 = std::time::Instant::now();
        let mut dev_input = InputFrame::default();
        if let Err(e) = self.backend.read(&mut self.sensor, &mut dev_input) {
            // The backend went silent or broke: the controller runs on the last frame, whose
            // stamps do not advance, so the supervisor latches `Stale(Sensors)` within
            // `sensor_timeout_ticks` and commands the safe state; the daemon stays up.
            self.backend_errors.0 += 1;
            self.backend_errors.1 = e;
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
        let door = self.door_next.take().map(|d| {
            self.ctl.set_door(&d);
            DoorMsg::from_detection(self.sensor.stamp, &d)
        });
        self.command = *self.ctl.tick(&self.sensor, &self.input, events);
        if let Err(e) = self.backend.write(&self.command) {
            self.backend_errors.0 += 1;
            self.backend_errors.1 = e;
        }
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
            door,
        };
        if let Some(r) = self.recorder.as_mut() {
            r.push(&self.last);
            self.stats.record_drops = r.drops;
        }
        self.backend.step();
        if self.reads_camera && self.ctl.wants_door() && self.door_next.is_none() && self.backend.depth_due() {
            if let Some(mut img) = self.depth.take() {
                let got = self.backend.read_depth(&mut img);
                if matches!(got, Ok(true)) {
                    self.offer_depth(&img);
                }
                self.depth = Some(img);
                got?;
            }
        }
        Ok(ns)
    }
}
