//! Door perception beside the tick, in one place: while the controller waits for a door,
//! depth images are offered here; the detection (or the reason there is none) enters the
//! next tick. Two ways to run it, chosen once at start-up:
//!
//! - inline, between ticks (lockstep and scenario runs: deterministic, the result enters
//!   the tick after the image);
//! - on its own thread (wall clock: detection takes milliseconds and allocates, which the
//!   1 kHz loop cannot afford): two preallocated image buffers circulate between the loop,
//!   which copies an image in, and the worker, which returns it with the result; the result
//!   is taken at a later tick boundary. The thread runs with normal scheduling whatever
//!   the control thread's priority. Either way the detection is recorded on `/door` at the
//!   tick that takes it, so replay is exact.

use crate::controller::Controller;
use edan_control::perception::{DoorDetection, PerceptionConfig, PerceptionError, Pinhole, detect_door};
use edan_hw::DepthImage;
use edan_model::Se3;
use nalgebra::{Matrix3, Vector3};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};

/// The camera pose K in C carried by an image.
pub fn camera_pose(img: &DepthImage) -> Se3 {
    let m = &img.x_camera_in_chair;
    Se3::new(Matrix3::from_fn(|r, c| m[c * 4 + r]), Vector3::new(m[12], m[13], m[14]))
}

/// Door perception on one image, with the intrinsics and camera pose it carries.
pub fn detect_in(img: &DepthImage, cfg: &PerceptionConfig) -> Result<DoorDetection, PerceptionError> {
    let k = Pinhole { fx: img.intrinsics.fx, fy: img.intrinsics.fy, cx: img.intrinsics.cx, cy: img.intrinsics.cy };
    detect_door(&img.depth_m, img.width, img.height, &k, &camera_pose(img), cfg)
}

/// Door perception's state between ticks.
pub struct Perception {
    /// Its parameters.
    pub cfg: PerceptionConfig,
    worker: Option<Worker>,
    in_flight: bool,
    next: Option<DoorDetection>,
    /// Images perception found no door in, and the last reason.
    pub failures: (u64, String),
}

impl Perception {
    /// Perception run inline, between ticks.
    pub fn inline(cfg: PerceptionConfig) -> Perception {
        Perception { cfg, worker: None, in_flight: false, next: None, failures: (0, String::new()) }
    }

    /// Perception on its own thread, with normal scheduling (start it before the control
    /// thread raises its own priority; it lowers its own in any case).
    pub fn threaded(cfg: PerceptionConfig) -> Perception {
        Perception { worker: Some(Worker::start()), ..Perception::inline(cfg) }
    }

    /// Whether an image is wanted now: the controller waits for a door, no detection is
    /// waiting for the next tick and none is being computed.
    pub fn wants_image(&self, ctl: &Controller) -> bool {
        ctl.wants_door() && self.next.is_none() && !self.in_flight
    }

    /// An image taken after the last tick: if one is wanted, detect (inline) or hand it to
    /// the worker (a copy; nothing happens if neither buffer is free).
    pub fn offer(&mut self, ctl: &Controller, img: &DepthImage) {
        if !self.wants_image(ctl) {
            return;
        }
        // The running task's door model says which side the hinge is on.
        let cfg = PerceptionConfig { hinge_side: ctl.door_model().map(|m| m.hinge_side), ..self.cfg };
        match &self.worker {
            None => {
                let r = detect_in(img, &cfg);
                self.hand_over(r);
            }
            Some(w) => self.in_flight = w.submit(img, cfg),
        }
    }

    /// Take a finished detection from the worker (at a tick boundary); kept only while the
    /// controller still waits for one.
    pub fn poll(&mut self, ctl: &Controller) {
        if let Some(r) = self.worker.as_ref().and_then(Worker::poll) {
            self.in_flight = false;
            if ctl.wants_door() {
                self.hand_over(r);
            }
        }
    }

    fn hand_over(&mut self, result: Result<DoorDetection, PerceptionError>) {
        match result {
            Ok(d) => self.next = Some(d),
            Err(e) => {
                self.failures.0 += 1;
                self.failures.1 = e.to_string();
            }
        }
    }

    /// The scheduling policy (`libc::SCHED_*`) the worker thread runs under, once it has
    /// started; None inline or before it starts.
    pub fn worker_policy(&self) -> Option<i32> {
        self.worker.as_ref().map(|w| w.policy.load(std::sync::atomic::Ordering::SeqCst)).filter(|p| *p >= 0)
    }

    /// The detection waiting for the next tick, taken out.
    pub fn take(&mut self) -> Option<DoorDetection> {
        self.next.take()
    }
}

/// Lower the calling thread to normal scheduling (SCHED_OTHER, nice 0): a thread started
/// from a SCHED_FIFO thread inherits its policy.
pub fn normal_scheduling() -> bool {
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: a plain syscall on the calling thread with a valid parameter.
    unsafe { libc::sched_setscheduler(0, libc::SCHED_OTHER, &param) == 0 }
}

struct Worker {
    /// The scheduling policy the worker thread runs under, once it has started (-1 before).
    policy: std::sync::Arc<std::sync::atomic::AtomicI32>,
    free: Receiver<Box<DepthImage>>,
    work: SyncSender<(Box<DepthImage>, PerceptionConfig)>,
    results: Receiver<Result<DoorDetection, PerceptionError>>,
}

impl Worker {
    fn start() -> Worker {
        let (free_tx, free) = sync_channel(2);
        let (work, work_rx) = sync_channel::<(Box<DepthImage>, PerceptionConfig)>(2);
        let (res_tx, results) = sync_channel(2);
        for _ in 0..2 {
            let _ = free_tx.send(DepthImage::boxed());
        }
        let policy = std::sync::Arc::new(std::sync::atomic::AtomicI32::new(-1));
        let seen = policy.clone();
        std::thread::Builder::new()
            .name("edan-perception".into())
            .spawn(move || {
                normal_scheduling();
                // SAFETY: a query of the calling thread's policy.
                seen.store(unsafe { libc::sched_getscheduler(0) }, std::sync::atomic::Ordering::SeqCst);
                for (img, cfg) in work_rx {
                    let r = detect_in(&img, &cfg);
                    if res_tx.send(r).is_err() || free_tx.send(img).is_err() {
                        break;
                    }
                }
            })
            .ok();
        Worker { policy, free, work, results }
    }

    /// Copy `img` to the worker, to be looked at with `cfg`; false when no buffer is free
    /// (then nothing is sent).
    fn submit(&self, img: &DepthImage, cfg: PerceptionConfig) -> bool {
        match self.free.try_recv() {
            Ok(mut buf) => {
                buf.stamp = img.stamp;
                buf.width = img.width;
                buf.height = img.height;
                buf.intrinsics = img.intrinsics;
                buf.x_camera_in_chair = img.x_camera_in_chair;
                let n = (img.width as usize * img.height as usize).min(buf.depth_m.len());
                buf.depth_m[..n].copy_from_slice(&img.depth_m[..n]);
                self.work.try_send((buf, cfg)).is_ok()
            }
            Err(_) => false,
        }
    }

    fn poll(&self) -> Option<Result<DoorDetection, PerceptionError>> {
        self.results.try_recv().ok()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_worker_runs_with_normal_scheduling_whatever_its_parent_has() {
        // A control thread that took SCHED_FIFO (where permitted) starts the worker.
        let (fifo, policy) = std::thread::spawn(|| {
            let param = libc::sched_param { sched_priority: 10 };
            // SAFETY: a plain syscall on this thread.
            let fifo = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0;
            let p = Perception::threaded(PerceptionConfig::default());
            let t0 = std::time::Instant::now();
            while p.worker_policy().is_none() && t0.elapsed() < std::time::Duration::from_secs(5) {
                std::thread::sleep(std::time::Duration::from_millis(1));
            }
            (fifo, p.worker_policy())
        })
        .join()
        .unwrap();
        if !fifo {
            println!("SCHED_FIFO not permitted here: the worker's policy is checked under a normal parent");
        }
        assert_eq!(policy, Some(libc::SCHED_OTHER), "the perception thread runs with normal scheduling");
    }
}
