//! The daemon's clocks: the monotonic time, absolute sleeps, SCHED_FIFO and mlockall for
//! the wall clock, the pacing of tick k's deadline, and the histograms of tick work and
//! wake-up lateness (allocated once, before the loop).

/// A histogram of durations at 1 µs resolution up to 20 ms.
#[derive(Debug)]
pub struct Histogram {
    bins: Vec<u32>,
    n: u64,
    max_ns: u64,
}

impl Default for Histogram {
    fn default() -> Self {
        Histogram { bins: vec![0; 20_001], n: 0, max_ns: 0 }
    }
}

impl Histogram {
    /// Count one duration.
    pub fn add(&mut self, ns: u64) {
        let b = ((ns / 1000) as usize).min(self.bins.len() - 1);
        self.bins[b] += 1;
        self.n += 1;
        self.max_ns = self.max_ns.max(ns);
    }
    /// The `q` quantile (0..1), µs (upper edge of its bin).
    pub fn quantile_us(&self, q: f64) -> f64 {
        if self.n == 0 {
            return f64::NAN;
        }
        let target = (q * self.n as f64).ceil().max(1.0) as u64;
        let mut acc = 0u64;
        for (i, c) in self.bins.iter().enumerate() {
            acc += *c as u64;
            if acc >= target {
                return (i + 1) as f64;
            }
        }
        self.max_ns as f64 * 1e-3
    }
    /// Samples.
    pub fn count(&self) -> u64 {
        self.n
    }
    /// Largest, µs.
    pub fn max_us(&self) -> f64 {
        self.max_ns as f64 * 1e-3
    }
    /// "p50 a µs, p99 b µs, p99.9 c µs, max d µs".
    pub fn summary(&self) -> String {
        format!(
            "p50 {:.0} µs, p99 {:.0} µs, p99.9 {:.0} µs, max {:.0} µs",
            self.quantile_us(0.5),
            self.quantile_us(0.99),
            self.quantile_us(0.999),
            self.max_us()
        )
    }
}

/// The monotonic clock, ns.
pub fn now_ns() -> u64 {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes the timespec we pass.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

fn sleep_until(deadline_ns: u64) {
    let ts =
        libc::timespec { tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t, tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long };
    // SAFETY: an absolute sleep on the monotonic clock; EINTR simply returns early.
    unsafe { libc::clock_nanosleep(libc::CLOCK_MONOTONIC, libc::TIMER_ABSTIME, &ts, std::ptr::null_mut()) };
}

/// Try SCHED_FIFO at `priority` and mlockall; returns (fifo granted, locked, warnings).
/// Applies to the calling thread (and the threads it starts later, which inherit it).
pub fn realtime_setup(priority: i32, lock: bool) -> (bool, bool, Vec<String>) {
    let mut w = Vec::new();
    let param = libc::sched_param { sched_priority: priority };
    // SAFETY: plain syscalls on this thread / process with valid arguments.
    let fifo = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) } == 0;
    if !fifo {
        w.push(format!(
            "SCHED_FIFO priority {priority} not permitted ({}): running with normal scheduling; grant CAP_SYS_NICE or an rtprio limit for real-time priority",
            std::io::Error::last_os_error()
        ));
    }
    let locked = lock && unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0;
    if lock && !locked {
        w.push(format!("mlockall failed ({}): memory may be paged; raise the memlock limit", std::io::Error::last_os_error()));
    }
    (fifo, locked, w)
}

/// Tick k's deadline: `start + k · period · scale` (wall clock: scale 1; lockstep paced at
/// `pace` × real time: 1/pace; lockstep as fast as possible: no deadline).
pub struct Pacer {
    start: u64,
    period_ns: u64,
    scale: Option<f64>,
}

impl Pacer {
    /// A pacer starting now.
    pub fn new(period_ns: u64, realtime: bool, pace: f64) -> Pacer {
        let scale = if realtime {
            Some(1.0)
        } else if pace > 0.0 {
            Some(1.0 / pace)
        } else {
            None
        };
        Pacer { start: now_ns(), period_ns, scale }
    }

    /// Sleep until tick `k`'s deadline; the wake-up lateness, ns (None when unpaced).
    pub fn wait(&self, k: u64) -> Option<u64> {
        let scale = self.scale?;
        let deadline = self.start + (k as f64 * self.period_ns as f64 * scale) as u64;
        if now_ns() < deadline {
            sleep_until(deadline);
        }
        Some(now_ns().saturating_sub(deadline))
    }
}
