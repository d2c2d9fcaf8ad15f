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

/// Tick k's deadline: `start + (k + skipped) · period · scale` (wall clock: scale 1;
/// lockstep paced at `pace` × real time: 1/pace; lockstep as fast as possible: no
/// deadline). A stall longer than a period (the process not scheduled, a slow first step)
/// drops the periods it missed: the schedule goes on from now, so one stall is one late
/// tick, not a backlog of ticks run back to back, each of them late. A tick whose own work
/// exceeds the period is still late every time (what the overrun limit is for).
pub struct Pacer {
    start: u64,
    period_ns: u64,
    scale: Option<f64>,
    skipped: u64,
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
        Pacer { start: now_ns(), period_ns, scale, skipped: 0 }
    }

    /// Tick `k`'s deadline on the monotonic clock, ns (None when unpaced).
    pub fn deadline(&self, k: u64) -> Option<u64> {
        let scale = self.scale?;
        Some(self.start + ((k + self.skipped) as f64 * self.period_ns as f64 * scale) as u64)
    }

    /// Sleep until tick `k`'s deadline; the wake-up lateness, ns (None when unpaced).
    pub fn wait(&mut self, k: u64) -> Option<u64> {
        let period = (self.period_ns as f64 * self.scale?) as u64;
        let deadline = self.deadline(k)?;
        if now_ns() < deadline {
            sleep_until(deadline);
        }
        let late = now_ns().saturating_sub(deadline);
        if period > 0 && late > period {
            self.skipped += late / period;
        }
        Some(late)
    }

    /// Periods dropped after stalls so far.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_stall_drops_the_missed_periods_instead_of_running_them_late() {
        let mut p = Pacer::new(1_000_000, true, 1.0);
        assert!(p.wait(0).unwrap() < 1_000_000);
        std::thread::sleep(std::time::Duration::from_millis(20)); // a 20 ms stall
        let late = p.wait(1).unwrap();
        assert!(late >= 18_000_000, "the tick after the stall is late: {late} ns");
        assert!(p.skipped() >= 18, "its missed periods are dropped: {}", p.skipped());
        // The next tick is due about now again, not 20 periods in the past (5 ms of slack
        // for a busy machine; without the drop it would be 18 ms in the past).
        let after = now_ns();
        let next = p.deadline(2).unwrap();
        assert!(next + 5_000_000 > after, "back on schedule: the next deadline is {} ms in the past", (after - next) as f64 * 1e-6);
        // Unpaced: no deadline at all.
        assert_eq!(Pacer::new(1_000_000, false, 0.0).wait(5), None);
    }
}
