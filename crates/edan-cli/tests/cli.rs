//! The `edan` binary as a user runs it: a daemon driven through the CLI (modes, a task
//! start and cancel, the head switch, teleop lines, estop, reset, shutdown), the teleop
//! deadman, a second daemon refused, recovery after `kill -9`, the CLI without a daemon,
//! and replay of what the daemon recorded. Each test on its own namespace.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

const EDAN: &str = env!("CARGO_BIN_EXE_edan");

fn asset(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets").join(rel)
}

/// The wall-clock tests run one at a time: their daemons run at SCHED_FIFO, and the one
/// waiting for a door renders depth images on its control thread (milliseconds each), so
/// two of them together can exhaust a core's real-time budget (sched_rt_runtime_us: 95 %)
/// and the kernel stalls every real-time thread on it for the rest of the period — the
/// misses would be the test harness's, not the daemon's.
static WALL_CLOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn wall_clock_alone() -> std::sync::MutexGuard<'static, ()> {
    WALL_CLOCK.lock().unwrap_or_else(|e| e.into_inner())
}

fn tmp(name: &str) -> PathBuf {
    std::env::temp_dir().join(format!("edan-cli-{}-{name}", std::process::id()))
}

fn edan(args: &[&str]) -> Output {
    Command::new(EDAN).args(args).output().unwrap()
}

fn edan_stdin(args: &[&str], input: &str) -> Output {
    edan_stdin_bytes(args, input.as_bytes())
}

fn edan_stdin_bytes(args: &[&str], input: &[u8]) -> Output {
    use std::io::Write;
    let mut c = Command::new(EDAN).args(args).stdin(Stdio::piped()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().unwrap();
    c.stdin.take().unwrap().write_all(input).unwrap();
    c.wait_with_output().unwrap()
}

fn text(o: &Output) -> String {
    format!("{}{}", String::from_utf8_lossy(&o.stdout), String::from_utf8_lossy(&o.stderr))
}

/// A daemon on its own namespace, killed and its shared memory removed when dropped.
struct Daemon {
    child: Child,
    ns: String,
}

impl Daemon {
    fn start(ns_suffix: &str, extra: &[&str]) -> Daemon {
        Self::start_in("scenes/open_floor.toml", ns_suffix, extra)
    }
    /// A daemon in the scene `scene` (relative to assets/).
    fn start_in(scene: &str, ns_suffix: &str, extra: &[&str]) -> Daemon {
        let ns = format!("t{}{ns_suffix}", std::process::id());
        let scene = asset(scene);
        let mut args = vec!["daemon", "--namespace", &ns, "--scene", scene.to_str().unwrap()];
        args.extend_from_slice(extra);
        let child = Command::new(EDAN).args(&args).stdout(Stdio::null()).stderr(Stdio::piped()).spawn().unwrap();
        let d = Daemon { child, ns };
        d.wait_ready();
        d
    }
    fn wait_ready(&self) {
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(20) {
            if edan(&["status", "--namespace", &self.ns]).status.code() == Some(0) {
                return;
            }
            std::thread::sleep(Duration::from_millis(100));
        }
        panic!("daemon on {} did not come up", self.ns);
    }
    fn status(&self) -> serde_json::Value {
        let o = edan(&["status", "--json", "--namespace", &self.ns]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    }
    /// Start the door task and wait until it has left `detect` (a door was found); returns
    /// the state it reached.
    fn start_door_task_and_wait_for_detection(&self) -> String {
        let o = self.cmd(&["task", "door"]);
        assert_eq!(o.status.code(), Some(0), "{}: {}", text(&o), self.status());
        let t0 = Instant::now();
        let mut state = String::new();
        while t0.elapsed() < Duration::from_secs(10) {
            state = self.status()["task"]["state"].as_str().unwrap_or("").to_string();
            if !state.is_empty() && state != "detect" {
                break;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        state
    }
    fn cmd(&self, args: &[&str]) -> Output {
        let mut a = args.to_vec();
        a.extend_from_slice(&["--namespace", &self.ns]);
        edan(&a)
    }
    fn wait_exit(&mut self) -> String {
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(20) {
            if let Some(st) = self.child.try_wait().unwrap() {
                let mut err = String::new();
                use std::io::Read;
                self.child.stderr.take().unwrap().read_to_string(&mut err).unwrap();
                assert!(st.success(), "daemon exited with {st}: {err}");
                return err;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
        panic!("daemon did not exit");
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        // Ask it to stop; kill it if it does not; remove what a killed one leaves behind.
        if let Ok(None) = self.child.try_wait() {
            let _ = edan(&["shutdown", "--namespace", &self.ns]);
            let t0 = Instant::now();
            while t0.elapsed() < Duration::from_secs(3) && matches!(self.child.try_wait(), Ok(None)) {
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
        let _ = edan_runtime::services::cleanup_dead(&self.ns);
        if let Ok(rd) = std::fs::read_dir("/dev/shm") {
            for e in rd.flatten() {
                if e.file_name().to_string_lossy().starts_with(&format!("edan_{}_", self.ns)) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
}

#[test]
fn the_cli_without_a_daemon_says_so_and_exits_3() {
    for args in [&["status"][..], &["mode", "hold"], &["switch"], &["estop"], &["teleop", "--stdin"]] {
        let mut a = args.to_vec();
        a.extend_from_slice(&["--namespace", "nobody-here"]);
        let o = edan(&a);
        assert_eq!(o.status.code(), Some(3), "{args:?}: {}", text(&o));
        assert!(text(&o).contains("no edan daemon is running on namespace 'nobody-here'"), "{}", text(&o));
    }
    let o = edan(&["mode", "turbo"]);
    assert_eq!(o.status.code(), Some(2), "clap rejects an unknown mode");
    assert!(text(&o).contains("turbo"));
}

#[test]
fn a_daemon_driven_through_the_cli() {
    let rec = tmp("drive.mcap");
    let mut d = Daemon::start("drive", &["--record", rec.to_str().unwrap()]);
    assert_eq!(d.status()["mode"], "hold");
    // Mode switch: accepted, visible in status within a few ticks.
    let o = d.cmd(&["mode", "manual-base", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let reply: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let at = reply["tick"].as_u64().unwrap();
    let s = d.status();
    assert_eq!(s["mode"], "manual-base");
    assert_eq!(s["manual_target"], "chair");
    assert!(s["tick"].as_u64().unwrap() >= at);
    // A cancel with no task is rejected, saying why; so is an unknown task. The door task
    // starts (it waits for a door in the depth image), shows in status, and cancels.
    let o = d.cmd(&["task", "cancel"]);
    assert_eq!(o.status.code(), Some(4));
    assert!(text(&o).contains("no task is running"));
    let o = d.cmd(&["task", "nosuch"]);
    assert_eq!(o.status.code(), Some(4));
    assert!(text(&o).contains("no task of that name"), "{}", text(&o));
    let o = d.cmd(&["task", "door"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let s = d.status();
    assert_eq!(s["mode"], "task", "{s}");
    assert_eq!(s["task"]["name"], "door", "{s}");
    let o = d.cmd(&["task", "cancel"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(d.status()["mode"], "hold");
    let o = d.cmd(&["mode", "manual-base"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    // Teleop lines drive the chair; garbage lines are reported and skipped.
    let o = edan_stdin(&["teleop", "--stdin", "--namespace", &d.ns], "axes 0.6 0 0\nsleep 2\naxes nan 0 0\nbogus\nzero\nsleep 0.3\n");
    assert_eq!(o.status.code(), Some(2), "bad lines give exit 2: {}", text(&o));
    let t = text(&o);
    assert!(t.contains("line 3") && t.contains("line 4: unknown command \"bogus\""), "{t}");
    let s = d.status();
    let x = s["chair"]["pose"][0].as_f64().unwrap();
    assert!(x > 0.2, "the chair drove forward under teleop: x = {x}");
    // Head switch: manual-base → manual-arm (translation).
    let presses = s["head_switch_presses"].as_u64().unwrap();
    assert_eq!(d.cmd(&["switch"]).status.code(), Some(0));
    let s = d.status();
    assert_eq!((s["mode"].as_str().unwrap(), s["manual_target"].as_str().unwrap()), ("manual-arm", "translation"));
    assert_eq!(s["head_switch_presses"].as_u64().unwrap(), presses + 1);
    // Emergency stop: latched; mode requests are refused with the reason until reset.
    assert_eq!(d.cmd(&["estop"]).status.code(), Some(0));
    let s = d.status();
    assert_eq!((s["estop"].as_bool(), s["mode"].as_str()), (Some(true), Some("hold")));
    assert_eq!(s["chair"]["eta_cmd"][0].as_f64(), Some(0.0));
    let o = d.cmd(&["mode", "whole-body"]);
    assert_eq!(o.status.code(), Some(4));
    assert!(text(&o).contains("emergency stop is latched"), "{}", text(&o));
    assert_eq!(d.cmd(&["reset"]).status.code(), Some(0));
    assert_eq!(d.status()["estop"].as_bool(), Some(false));
    // A line that is not UTF-8 is one bad line, reported with its number; the lines after
    // it still go out (here: the emergency stop).
    let o = edan_stdin_bytes(&["teleop", "--stdin", "--namespace", &d.ns], b"mode manual-base\n\xff\xfe\nestop\n");
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("line 2: not UTF-8") && text(&o).contains("estop: accepted"), "{}", text(&o));
    assert_eq!(d.status()["estop"].as_bool(), Some(true));
    assert_eq!(d.cmd(&["reset"]).status.code(), Some(0));
    let o = d.cmd(&["reset"]);
    assert_eq!(o.status.code(), Some(4), "nothing to reset");
    let o = d.cmd(&["mode", "whole-body"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let s = d.status();
    assert_eq!(s["mode"], "whole-body", "{s}");
    // Shutdown: the daemon stops cleanly and its recording replays bit for bit.
    assert_eq!(d.cmd(&["shutdown"]).status.code(), Some(0));
    let err = d.wait_exit();
    assert!(err.contains("stopped (shutdown requested)"), "{err}");
    let o = edan(&["replay", rec.to_str().unwrap(), "--verify"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("identical bit for bit"));
    let o = edan(&["report", rec.to_str().unwrap(), "--json"]);
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(rep["finished"].as_bool().unwrap());
    assert!(rep["metrics"]["events"].as_f64().unwrap() >= 6.0, "the accepted requests are recorded");
    std::fs::remove_file(&rec).ok();
}

#[test]
fn teleop_deadman_zeroes_the_input_200_ms_after_the_last_message() {
    let rec = tmp("deadman.mcap");
    let mut d = Daemon::start("deadman", &["--record", rec.to_str().unwrap()]);
    assert_eq!(d.cmd(&["mode", "manual-base"]).status.code(), Some(0));
    // Axes held for 1 s at 50 Hz, as `edan teleop` sends them, then silence (no zero sent).
    let last_sent_tick = {
        let node = edan_runtime::services::node(&d.ns, "deadman-test").unwrap();
        // Another process publishing the wrong payload type on the input service is refused
        // by iceoryx2 (type-checked services); the daemon is not disturbed.
        let wrong = edan_runtime::services::publisher::<edan_hw::InputFrame>(&node, &d.ns, "input");
        assert!(wrong.is_err_and(|e| e.to_string().contains("Incompatible")), "a wrongly typed publisher is refused");
        let input = edan_runtime::services::publisher::<edan_runtime::TeleopFrame>(&node, &d.ns, "input").unwrap();
        let key = edan_runtime::access::read_key(&d.ns).unwrap();
        let state = edan_runtime::services::subscriber::<edan_runtime::RobotState>(&node, &d.ns, "state").unwrap();
        let mut tick = 0;
        for _ in 0..50 {
            let f = edan_hw::InputFrame { axes: [0.5, 0.0, 0.0], valid: 1, ..Default::default() };
            input.send_copy(edan_runtime::TeleopFrame::signed(f, Some(&key))).unwrap();
            // The daemon's tick when this message went out (the latest published state).
            while let Ok(Some(x)) = state.receive() {
                tick = x.payload().stamp.tick;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        tick
    };
    // The chair's command ramps down once the deadman fired; the daemon runs at real time on
    // the simulated clock, which a loaded machine can hold back: wait up to 5 s of wall time
    // (the deadman's 200 ticks themselves are checked on the recording below).
    let t0 = std::time::Instant::now();
    let mut s = d.status();
    while s["chair"]["eta_cmd"][0].as_f64() != Some(0.0) && t0.elapsed().as_secs_f64() < 5.0 {
        std::thread::sleep(Duration::from_millis(100));
        s = d.status();
    }
    assert_eq!(s["chair"]["eta_cmd"][0].as_f64(), Some(0.0), "zero velocity once the deadman fired");
    assert_eq!(d.cmd(&["shutdown"]).status.code(), Some(0));
    d.wait_exit();
    let buf = std::fs::read(&rec).unwrap();
    let mut last_nonzero = None;
    let mut nonzero = 0;
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        if m.channel.topic == "/input" {
            let f = edan_runtime::cdr::decode::<edan_hw::InputFrame>(&m.data).unwrap();
            if f.axes[0] != 0.0 {
                last_nonzero = Some(f.stamp.tick);
                nonzero += 1;
            }
        }
    }
    let last = last_nonzero.expect("teleop input reached the controller");
    println!("input held for {nonzero} ticks; last message at tick {last_sent_tick}, last non-zero input at tick {last}");
    assert!(nonzero > 500, "the input was held while teleop ran ({nonzero} ticks)");
    // The daemon takes the message at the next tick boundary and holds it exactly 200 ticks.
    assert!(
        last >= last_sent_tick + 200 && last <= last_sent_tick + 200 + 10,
        "zeroed 200 ticks after the last message ({last} vs {last_sent_tick})"
    );
    std::fs::remove_file(&rec).ok();
}

#[test]
fn a_second_daemon_on_the_same_namespace_is_refused() {
    let d = Daemon::start("second", &[]);
    let scene = asset("scenes/open_floor.toml");
    let o = edan(&["daemon", "--namespace", &d.ns, "--scene", scene.to_str().unwrap(), "--max-ticks", "10"]);
    assert_ne!(o.status.code(), Some(0));
    assert!(text(&o).contains(&format!("a daemon is already running on namespace '{}'", d.ns)), "{}", text(&o));
    // The first is unaffected.
    assert_eq!(d.status()["mode"], "hold");
}

#[test]
fn after_kill_9_the_next_daemon_starts_and_the_recording_is_readable() {
    let rec = tmp("killed.mcap");
    let mut d = Daemon::start("kill", &["--record", rec.to_str().unwrap(), "--pace", "0"]);
    std::thread::sleep(Duration::from_millis(1500));
    // SIGKILL: no chance to clean up shared memory or finish the file.
    unsafe { libc::kill(d.child.id() as i32, libc::SIGKILL) };
    d.child.wait().unwrap();
    let o = edan(&["status", "--namespace", &d.ns]);
    assert_eq!(o.status.code(), Some(3), "a dead daemon is not a running one: {}", text(&o));
    // The next daemon on the namespace cleans up and starts.
    let d2 = Daemon::start("kill", &["--max-ticks", "100000"]);
    assert_eq!(d2.status()["mode"], "hold");
    // The killed daemon's file reads up to its last complete chunk, and replays exactly over
    // it; the file is cut, and the exit code says so (5, partial).
    let o = edan(&["replay", rec.to_str().unwrap(), "--verify"]);
    assert_eq!(o.status.code(), Some(5), "{}", text(&o));
    let t = text(&o);
    assert!(t.contains("warning") && t.contains("identical bit for bit"), "{t}");
    drop(d2);
    std::fs::remove_file(&rec).ok();
}

#[test]
fn sigterm_stops_the_daemon_safely_and_finishes_the_recording() {
    let rec = tmp("sigterm.mcap");
    let mut d = Daemon::start("term", &["--record", rec.to_str().unwrap()]);
    assert_eq!(d.cmd(&["mode", "manual-base"]).status.code(), Some(0));
    unsafe { libc::kill(d.child.id() as i32, libc::SIGTERM) };
    let err = d.wait_exit();
    assert!(err.contains("stopped (signal)"), "{err}");
    let o = edan(&["report", rec.to_str().unwrap(), "--json"]);
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(rep["finished"].as_bool().unwrap(), "the summary was written");
    let o = edan(&["replay", rec.to_str().unwrap(), "--verify"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    std::fs::remove_file(&rec).ok();
}

#[test]
fn wall_clock_mode_counts_deadlines_and_replays_like_lockstep() {
    let _alone = wall_clock_alone();
    let rec = tmp("rt.mcap");
    let mut d = Daemon::start("rt", &["--realtime", "--record", rec.to_str().unwrap()]);
    assert_eq!(d.cmd(&["mode", "manual-base"]).status.code(), Some(0));
    let o = edan_stdin(&["teleop", "--stdin", "--namespace", &d.ns], "axes 0.4 0.2 0\nsleep 1\nzero\n");
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let s = d.status();
    assert_eq!(s["loop"]["realtime"], true);
    assert!(s["loop"]["deadline_misses"].as_u64().is_some());
    assert_eq!(d.cmd(&["shutdown"]).status.code(), Some(0));
    let err = d.wait_exit();
    assert!(err.contains("deadline misses"), "{err}");
    let o = edan(&["replay", rec.to_str().unwrap(), "--verify"]);
    assert_eq!(o.status.code(), Some(0), "the wall-clock run's commands replay bit for bit: {}", text(&o));
    std::fs::remove_file(&rec).ok();
}

fn payloads(path: &Path) -> std::collections::BTreeMap<String, Vec<Vec<u8>>> {
    let buf = std::fs::read(path).unwrap();
    let mut out: std::collections::BTreeMap<String, Vec<Vec<u8>>> = Default::default();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        out.entry(m.channel.topic.clone()).or_default().push(m.data.to_vec());
    }
    out
}

#[test]
fn the_simulator_in_its_own_process_records_exactly_what_the_in_process_one_does() {
    let (a, b) = (tmp("inproc.mcap"), tmp("sep.mcap"));
    let sc = asset("scenarios/following.toml");
    let o = edan(&["sim", "run", sc.to_str().unwrap(), "--record", a.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = edan(&["sim", "run", sc.to_str().unwrap(), "--backend", "sim-process", "--record", b.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let (pa, pb) = (payloads(&a), payloads(&b));
    assert_eq!(pa.keys().collect::<Vec<_>>(), pb.keys().collect::<Vec<_>>());
    for (topic, msgs) in &pa {
        if topic != "/loop" {
            assert!(msgs == &pb[topic], "{topic} differs between the in-process and the separate-process simulator");
        }
    }
    let o = edan(&["replay", b.to_str().unwrap(), "--verify"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    std::fs::remove_file(&a).ok();
    std::fs::remove_file(&b).ok();
}

#[test]
fn a_daemon_with_the_sim_process_backend_and_recovery_after_the_simulator_is_killed() {
    let rec = tmp("simproc.mcap");
    let mut d = Daemon::start("sp", &["--backend", "sim-process", "--record", rec.to_str().unwrap()]);
    assert_eq!(d.cmd(&["mode", "manual-base"]).status.code(), Some(0));
    let o = edan_stdin(&["teleop", "--stdin", "--namespace", &d.ns], "axes 0.5 0 0\nsleep 3\nzero\n");
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    // (3 s of wall time: the handshakes make this run slower than real time on a loaded machine.)
    let x = d.status()["chair"]["pose"][0].as_f64().unwrap();
    assert!(x > 0.05, "the chair moved in the separate simulator: x = {x}");
    // kill -9 the simulator process: the daemon's watchdog holds the robot safe (stale
    // sensor stream) and stays up to say so; shutdown finishes its file.
    let sims = edan_runtime::services::alive(&d.ns, edan_runtime::services::SIM_NODE).unwrap();
    assert_eq!(sims.len(), 1, "the daemon started one simulator process");
    unsafe { libc::kill(sims[0] as i32, libc::SIGKILL) };
    let t0 = Instant::now();
    let fault = loop {
        // (While the daemon waits out the simulator's timeout, 5 s, it publishes no state.)
        let o = edan(&["status", "--json", "--namespace", &d.ns]);
        let st: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_default();
        if let Some(f) = st["fault"].as_str() {
            break f.to_string();
        }
        assert!(t0.elapsed() < Duration::from_secs(30), "the daemon noticed the dead simulator: {}", text(&o));
        std::thread::sleep(Duration::from_millis(100));
    };
    assert!(fault.contains("sensor stream stale"), "{fault}");
    assert_eq!(d.cmd(&["mode", "manual-base"]).status.code(), Some(4), "no motion while the fault is latched");
    assert_eq!(d.cmd(&["shutdown"]).status.code(), Some(0));
    let err = d.wait_exit();
    assert!(err.contains("the backend failed") && err.contains("simulator process"), "{err}");
    let o = edan(&["replay", rec.to_str().unwrap(), "--verify"]);
    assert_eq!(o.status.code(), Some(0), "the recording, simulator death included, replays: {}", text(&o));
    // The next daemon on the namespace starts its own simulator again.
    let d2 = Daemon::start("sp", &["--backend", "sim-process"]);
    assert_eq!(d2.status()["mode"], "hold");
    assert_eq!(d2.cmd(&["shutdown"]).status.code(), Some(0));
    std::fs::remove_file(&rec).ok();
}

#[test]
fn depth_images_arrive_over_iceoryx2_from_the_door_scene() {
    let rec = tmp("depth.mcap");
    let mut d = Daemon::start_in("scenes/door.toml", "depth", &["--record", rec.to_str().unwrap()]);
    let ns = d.ns.clone();
    let node = edan_runtime::services::node(&ns, "depth-test").unwrap();
    let sub = edan_runtime::services::depth_service(&node, &ns).unwrap().subscriber_builder().create().unwrap();
    let t0 = Instant::now();
    let mut got = Vec::new();
    while got.len() < 3 && t0.elapsed() < Duration::from_secs(10) {
        while let Ok(Some(img)) = sub.receive() {
            let im = img.payload();
            let n = (im.width * im.height) as usize;
            let valid = im.depth_m[..n].iter().filter(|z| **z > 0.0).count();
            got.push((im.stamp.tick, im.width, im.height, valid, n));
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    assert!(got.len() >= 3, "{got:?}");
    for (tick, w, h, valid, n) in &got {
        assert!(*w > 0 && *h > 0 && *valid > n / 2, "image at tick {tick}: {valid} of {n} pixels see something");
    }
    // Frames about 33 ticks apart (30 Hz).
    let gap = got[2].0 - got[1].0;
    assert!((30..=37).contains(&gap) || (63..=70).contains(&gap), "30 Hz frames: {got:?}");
    // The door task started through the CLI finds the door in the daemon's own images (the
    // daemon hands the next published image to perception) and moves on from `detect`.
    let state = d.start_door_task_and_wait_for_detection();
    assert!(["stow", "approach"].contains(&state.as_str()), "the daemon's task left detect: {state:?}");
    let o = d.cmd(&["task", "cancel"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    drop(sub);
    drop(node);
    // The recording keeps them at daemon.depth_record_hz (2 Hz), decodable like the rest.
    std::thread::sleep(Duration::from_millis(1200));
    assert_eq!(d.cmd(&["shutdown"]).status.code(), Some(0));
    d.wait_exit();
    let o = edan(&["report", rec.to_str().unwrap(), "--json"]);
    let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(rep["channels"]["/depth"].as_u64().unwrap() >= 2, "{rep}");
    std::fs::remove_file(&rec).ok();
}

#[test]
fn help_has_examples_and_completions_are_generated() {
    for args in [&["--help"][..], &["daemon", "--help"], &["teleop", "--help"], &["sim", "run", "--help"], &["replay", "--help"]] {
        let o = edan(args);
        assert_eq!(o.status.code(), Some(0));
        assert!(text(&o).contains("Examples:"), "{args:?}: {}", text(&o));
    }
    let o = edan(&["completions", "bash"]);
    assert_eq!(o.status.code(), Some(0));
    let t = text(&o);
    assert!(t.contains("complete") && t.contains("teleop") && t.contains("whole-body"), "bash completion lists commands and modes");
    let o = edan(&["sim", "run", "/nonexistent/scenario.toml"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("/nonexistent/scenario.toml"), "{}", text(&o));
    let o = edan(&["daemon", "--pace", "-1", "--namespace", "x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o).contains("--pace"), "{}", text(&o));
}

#[test]
fn demo_runs_the_door_task_and_writes_its_recording() {
    let rec = std::env::temp_dir().join(format!("edan_demo_{}.mcap", std::process::id()));
    let o = edan(&["demo", "--json", "--record", rec.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["passed"], true);
    let states: Vec<&str> = v["phases"].as_array().unwrap().iter().map(|p| p["state"].as_str().unwrap()).collect();
    assert_eq!(states.first(), Some(&"detect"));
    assert_eq!(states.last(), Some(&"done"), "{states:?}");
    for s in ["pass", "behind", "close", "press_shut"] {
        assert!(states.contains(&s), "{s} in {states:?}");
    }
    assert_eq!(v["metrics"]["door_latched_final"], 1.0, "closed and latched behind the chair");
    assert!(v["metrics"]["task_time_s"].as_f64().unwrap() > 10.0);
    let o = edan(&["replay", rec.to_str().unwrap(), "--verify"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    std::fs::remove_file(rec).ok();
}

#[test]
fn on_the_wall_clock_the_door_is_detected_beside_the_loop_and_replays() {
    let _alone = wall_clock_alone();
    let rec = tmp("rtdoor.mcap");
    let mut d = Daemon::start_in("scenes/door.toml", "rtdoor", &["--realtime", "--record", rec.to_str().unwrap()]);
    let state = d.start_door_task_and_wait_for_detection();
    assert!(["stow", "approach"].contains(&state.as_str()), "left detect on the wall clock: {state:?}: {}", d.status());
    let o = d.cmd(&["shutdown"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    d.wait_exit();
    // The detection arrived at some tick boundary; the recording carries it, so replay is exact.
    let o = edan(&["replay", rec.to_str().unwrap(), "--verify"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    std::fs::remove_file(rec).ok();
}

#[test]
fn only_holders_of_the_daemons_key_command_the_robot() {
    use std::os::unix::fs::PermissionsExt;
    let d = Daemon::start("acc", &[]);
    let key = edan_runtime::access::key_path(&d.ns);
    let mode = std::fs::metadata(&key).unwrap().permissions().mode() & 0o777;
    assert_eq!(mode, 0o600, "the key is readable by the daemon's user only");
    // No key (a client that cannot read it: the file moved away while it runs) and a forged
    // key (the file's bytes replaced): refused and counted. The daemon keeps its key in memory.
    let real = std::fs::read(&key).unwrap();
    let aside = key.with_extension("aside");
    std::fs::rename(&key, &aside).unwrap();
    let o = edan(&["mode", "manual-base", "--namespace", &d.ns]);
    std::fs::rename(&aside, &key).unwrap();
    assert_eq!(o.status.code(), Some(4), "{}", text(&o));
    assert!(text(&o).contains("not authorized") && text(&o).contains("cannot read the daemon's key"), "{}", text(&o));
    std::fs::write(&key, [0u8; 32]).unwrap();
    let o = edan(&["estop", "--namespace", &d.ns]);
    assert_eq!(o.status.code(), Some(4), "{}", text(&o));
    assert!(text(&o).contains("not authorized"), "{}", text(&o));
    // Teleop with the forged key: refused at its first (signed) ping, said, exit 4, and
    // nothing streamed.
    let o = Command::new(EDAN).args(["teleop", "--stdin", "--namespace", &d.ns]).stdin(std::process::Stdio::null()).output().unwrap();
    std::fs::write(&key, &real).unwrap();
    assert_eq!(o.status.code(), Some(4), "{}", text(&o));
    assert!(text(&o).contains("refuses this client") && text(&o).contains("edan daemon --help"), "{}", text(&o));
    // The loop statistics are published every 100 ticks: wait for the count.
    let t0 = std::time::Instant::now();
    let mut st = d.status();
    while st["loop"]["refused"] != 3 && t0.elapsed().as_secs_f64() < 3.0 {
        std::thread::sleep(std::time::Duration::from_millis(50));
        st = d.status();
    }
    assert_eq!(st["mode"], "hold", "no refused command took effect");
    assert_eq!(st["estop"], false);
    assert_eq!(st["loop"]["refused"], 3, "{st}");
    // With the key: the ping passes and the frames stream.
    let o = edan_stdin(&["teleop", "--stdin", "--namespace", &d.ns], "axes 0.5 0 0\nsleep 0.3\n");
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert_eq!(d.status()["loop"]["refused"], 3);
    // Another unprivileged user (when the tests run as root): iceoryx2's owner-only files
    // already keep it out; either way nothing it sends is obeyed.
    // The binary is copied where that user can execute it: the checkout (and its target
    // directory) may sit in a directory only this user can enter (a 0700 home, `mktemp -d`).
    let exe_dir = std::env::temp_dir().join(format!("edan-access-{}", std::process::id()));
    let exe = exe_dir.join("edan");
    // The binary alone: it carries the packaged assets, which that user's process unpacks into
    // its own cache (nobody has no home: the private /tmp/edan-cache-<uid>).
    let copied = (|| -> std::io::Result<()> {
        std::fs::create_dir_all(&exe_dir)?;
        std::fs::set_permissions(&exe_dir, std::fs::Permissions::from_mode(0o755))?;
        std::fs::copy(EDAN, &exe)?;
        std::fs::set_permissions(&exe, std::fs::Permissions::from_mode(0o755))?;
        Ok(())
    })();
    let nobody = |args: &[&str], env: Option<&Path>| {
        let mut c = Command::new("runuser");
        c.args(["-u", "nobody", "--"]).arg(&exe).args(args).current_dir(&exe_dir).env_remove("XDG_RUNTIME_DIR");
        match env {
            Some(d) => c.env("EDAN_RUNTIME_DIR", d),
            None => c.env_remove("EDAN_RUNTIME_DIR"),
        };
        c.output().ok()
    };
    let can_run = match (&copied, unsafe { libc::geteuid() } == 0) {
        (Ok(()), true) => nobody(&["--version"], None).is_some_and(|o| o.status.success()),
        (Err(e), _) => {
            println!("skipped the other-user checks: cannot copy the binary to {}: {e}", exe.display());
            false
        }
        _ => false,
    };
    if can_run {
        // Another user, in its own runtime directory: no daemon of its own there, and ours
        // untouched.
        let o = nobody(&["estop", "--namespace", &d.ns], None).unwrap();
        println!("as nobody: {}", text(&o));
        assert_eq!(o.status.code(), Some(3), "{}", text(&o));
        // Pointed at ours: iceoryx2's owner-only files or the unreadable key refuse it.
        let ours = edan_runtime::access::runtime_dir();
        let o = nobody(&["estop", "--namespace", &d.ns], Some(&ours)).unwrap();
        println!("as nobody, in our runtime directory: {}", text(&o));
        assert_ne!(o.status.code(), Some(0), "{}", text(&o));
        assert!(text(&o).contains("another user") || text(&o).contains("not authorized"), "{}", text(&o));
        assert_eq!(d.status()["estop"], false);
        // Its own daemon on the same namespace, at the same time as ours: each user commands
        // their own.
        let mut theirs = Command::new("runuser")
            .args(["-u", "nobody", "--"])
            .arg(&exe)
            .args(["daemon", "--namespace", &d.ns, "--max-ticks", "20000"])
            .current_dir(&exe_dir)
            .env_remove("XDG_RUNTIME_DIR")
            .env_remove("EDAN_RUNTIME_DIR")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let t0 = std::time::Instant::now();
        let mut up = false;
        while t0.elapsed().as_secs_f64() < 20.0 {
            if nobody(&["status", "--namespace", &d.ns, "--json"], None).is_some_and(|o| o.status.success()) {
                up = true;
                break;
            }
            std::thread::sleep(std::time::Duration::from_millis(200));
        }
        if !up {
            let _ = theirs.kill();
            let out = theirs.wait_with_output().unwrap();
            panic!("the other user's daemon starts beside ours on the same namespace: {}", String::from_utf8_lossy(&out.stderr));
        }
        let o = nobody(&["estop", "--namespace", &d.ns], None).unwrap();
        assert_eq!(o.status.code(), Some(0), "the other user commands their own daemon: {}", text(&o));
        assert_eq!(d.status()["estop"], false, "and not ours");
        let o = nobody(&["shutdown", "--namespace", &d.ns], None).unwrap();
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        let _ = theirs.wait();
    } else {
        println!("skipped the other-user checks: they need root, runuser and the user nobody, and the binary executable by nobody");
    }
    std::fs::remove_dir_all(&exe_dir).ok();
    // The daemon's own user, with its key: obeyed.
    assert_eq!(d.cmd(&["mode", "manual-base"]).status.code(), Some(0));
    drop(d);
    assert!(!key.exists(), "the key file goes with the daemon");
}

#[test]
fn a_scenario_run_killed_at_random_moments_leaves_a_file_that_reads_and_replays() {
    // Three moments from a fixed seed (a test must be repeatable), spread over the run.
    let mut x: u64 = 0x2545_f491_4f6c_dd1d;
    for i in 0..3 {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        let ms = 400 + x % 1600;
        let rec = tmp(&format!("sigkill{i}.mcap"));
        // The door scenario: 150 s simulated take several seconds, so the kill falls mid-run.
        let scenario = asset("scenarios/door.toml");
        let mut c = Command::new(EDAN)
            .args(["sim", "run", scenario.to_str().unwrap(), "--record", rec.to_str().unwrap()])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        std::thread::sleep(Duration::from_millis(ms));
        unsafe { libc::kill(c.id() as i32, libc::SIGKILL) };
        c.wait().unwrap();
        if !rec.exists() {
            continue; // killed before the file was created
        }
        // A killed run's file is cut: report and replay work on what was read, say so in the
        // JSON, and exit 5 (partial); a file with no tick yet names the missing channels.
        let o = edan(&["report", rec.to_str().unwrap(), "--json"]);
        let rep: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&o)));
        if rep["missing"].is_array() {
            assert_eq!(o.status.code(), Some(1), "killed at {ms} ms: {}", text(&o));
            assert!(text(&o).contains("no messages on"), "{}", text(&o));
            continue;
        }
        // (A run that finished before the kill is a whole file: exit 0.)
        let want = if rep["finished"] == true { 0 } else { 5 };
        assert_eq!(rep["truncated"].is_string(), want == 5, "killed at {ms} ms: the report says whether the file is cut: {rep}");
        assert_eq!(o.status.code(), Some(want), "killed at {ms} ms: report: {}", text(&o));
        let o = edan(&["replay", rec.to_str().unwrap(), "--verify"]);
        let t = text(&o);
        println!("killed at {ms} ms: {}", t.lines().last().unwrap_or(""));
        assert_eq!(o.status.code(), Some(want), "killed at {ms} ms: replay: {t}");
        assert!(t.contains("identical bit for bit"), "{t}");
        std::fs::remove_file(&rec).ok();
    }
}

#[test]
fn the_simulator_process_watchdog_holds_the_robot_safe_when_the_daemon_dies() {
    let mut d = Daemon::start("wd", &["--backend", "sim-process"]);
    assert_eq!(d.cmd(&["mode", "manual-base"]).status.code(), Some(0));
    unsafe { libc::kill(d.child.id() as i32, libc::SIGKILL) };
    d.child.wait().unwrap();
    // The simulator process shares the daemon's stderr; it ends once it sees the daemon's
    // node dead, closing the pipe.
    let mut err = String::new();
    use std::io::Read;
    let mut pipe = d.child.stderr.take().unwrap();
    let reader = std::thread::spawn(move || {
        let _ = pipe.read_to_string(&mut err);
        err
    });
    let t0 = Instant::now();
    while !reader.is_finished() {
        assert!(t0.elapsed() < Duration::from_secs(30), "the simulator process outlived its daemon");
        std::thread::sleep(Duration::from_millis(50));
    }
    let err = reader.join().unwrap();
    assert!(err.contains("watchdog:") && err.contains("chair inhibited, arm braked"), "{err}");
}

#[test]
fn injected_slow_ticks_are_counted_and_sustained_overruns_latch_the_safe_state() {
    let _alone = wall_clock_alone();
    // Wall clock; the simulated driver stalls 2 ms per read for 5 ticks at 1 s (a short burst:
    // counted, no fault), then 3 ms per read for 300 ticks from 2.5 s (sustained: the daemon's
    // overrun limit of 50 consecutive misses latches the safe state).
    let faults = tmp("slow.toml");
    std::fs::write(
        &faults,
        "[[fault]]\nkind = \"slow_tick\"\nat = 1.0\nuntil = 1.005\nvalue = 2.0\n[[fault]]\nkind = \"slow_tick\"\nat = 2.5\nuntil = 2.8\nvalue = 3.0\n",
    )
    .unwrap();
    let d = Daemon::start("slow", &["--realtime", "--faults", faults.to_str().unwrap()]);
    let wait_until = |t: f64| {
        let t0 = Instant::now();
        loop {
            let st = d.status();
            if st["time_s"].as_f64().unwrap_or(0.0) >= t || t0.elapsed() > Duration::from_secs(20) {
                return st;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    };
    let st = wait_until(1.8);
    let misses = st["loop"]["deadline_misses"].as_u64().unwrap();
    println!("after the burst: {misses} misses, fault {}", st["fault"]);
    assert!(misses >= 5, "the stalled ticks were counted: {st}");
    assert!(st["fault"].is_null(), "a short burst is no fault: {st}");
    let st = wait_until(3.5);
    println!("after the sustained stall: {} misses, fault {}", st["loop"]["deadline_misses"], st["fault"]);
    assert!(st["fault"].as_str().is_some_and(|f| f.contains("overruns")), "{st}");
    assert_eq!(st["mode"], "hold");
    std::fs::remove_file(&faults).ok();
}

#[test]
fn out_of_range_cli_arguments_are_refused_naming_the_argument() {
    for (args, needle) in [
        (vec!["daemon", "--pace", "-1"], "--pace"),
        (vec!["daemon", "--pace", "nan"], "--pace"),
        (vec!["daemon", "--namespace", "../../etc"], "--namespace"),
        (vec!["sweep", "--runs", "0"], "--runs"),
        (vec!["sweep", "--runs", "3", "--only", "3"], "--only 3"),
        (vec!["sweep", "--runs", "3", "--closer-share", "1.5"], "--closer-share"),
        (vec!["sweep", "--runs", "3", "--shard", "3/3"], "--shard"),
        (vec!["sweep", "--runs", "3", "--shard", "1/0"], "--shard"),
        (vec!["sweep", "--runs", "3", "--shard", "x"], "--shard"),
        (vec!["sweep", "--runs", "2", "--shard", "2/4"], "--shard 2/4"),
        (vec!["sweep", "--runs", "3", "--shard", "0/2", "--only", "1"], "--shard"),
        (vec!["sweep", "--runs", "3", "--nominal-robot", "--calibrate"], "--calibrate"),
        (vec!["plants", "manual_drive", "--runs", "0"], "--runs"),
        (vec!["sim", "run", "manual_drive", "--pace", "-2"], "--pace"),
        (vec!["soak", "--minutes", "0"], "--minutes"),
        (vec!["soak", "--minutes", "99999999999999999999999"], "minutes"),
        (vec!["mode", "warp-drive"], "warp-drive"),
        (vec!["sim", "run", "/nonexistent.toml"], "/nonexistent.toml"),
        (vec!["daemon", "--faults", "/nonexistent-faults.toml"], "/nonexistent-faults.toml"),
        (vec!["replay", "/nonexistent.mcap"], "/nonexistent.mcap"),
    ] {
        let o = edan(&args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {t}");
        assert!(t.contains(needle), "{args:?} names {needle}: {t}");
        assert!(!t.contains("panicked"), "{args:?}: {t}");
    }
}

#[test]
fn a_sweeps_shards_are_its_variations_split_and_a_shard_runs_them() {
    let list = |extra: &[&str]| {
        let mut a = vec!["sweep", "--runs", "23", "--seed", "5", "--list", "--json"];
        a.extend_from_slice(extra);
        let o = edan(&a);
        assert_eq!(o.status.code(), Some(0), "{a:?}: {}", text(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["variations"].as_array().unwrap().clone()
    };
    let all = list(&[]);
    assert_eq!(all.len(), 23);
    // Four shards: disjoint, together the whole sweep, each row the whole sweep's row.
    let mut seen = vec![0; 23];
    for i in 0..4 {
        let shard = format!("{i}/4");
        for row in list(&["--shard", &shard]) {
            let k = row["index"].as_u64().unwrap() as usize;
            assert_eq!(k % 4, i, "{shard}: {row}");
            assert_eq!(row, all[k], "{shard}: the same variation as in the whole sweep");
            seen[k] += 1;
        }
    }
    assert!(seen.iter().all(|n| *n == 1), "every variation in exactly one shard: {seen:?}");
    // A shard runs what it lists (one variation here: --runs 2, shard 1/2 is run 1).
    let o = edan(&["sweep", "--runs", "2", "--seed", "5", "--shard", "1/2", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", text(&o)));
    assert_eq!(v["shard"], "1/2");
    let rows = v["results"].as_array().unwrap();
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["index"], 1);
    assert_eq!(rows[0]["seed"], all[1]["seed"]);
    assert_eq!(rows[0]["shift"], all[1]["shift"]);
    assert!(rows[0]["metrics"]["task_time_s"].is_number(), "{}", rows[0]);
    assert_eq!(o.status.code(), Some(if rows[0]["passed"] == true { 0 } else { 1 }));
}

#[test]
fn one_sweep_variation_runs_alone_and_is_recorded() {
    // `--only` runs the variation the full sweep's table lists under that index (same draw,
    // same seed), and `--record` writes it where a user can replay or plot it.
    let dir = tmp("sweep-record");
    // On the scene's own robot (`--nominal-robot`; by default each run draws its own plant).
    let o = edan(&["sweep", "--runs", "50", "--only", "7", "--nominal-robot", "--record", dir.to_str().unwrap(), "--json"]);
    let t = text(&o);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {t}"));
    let rows = v["results"].as_array().unwrap();
    assert_eq!(rows.len(), 1, "{t}");
    assert_eq!(rows[0]["index"], 7);
    assert_eq!(rows[0]["seed"], 8, "the sweep's seed for run 7 with --seed 1");
    assert_eq!(rows[0]["closer_torque"], 0.0, "run 7 draws no closer");
    assert_eq!(rows[0]["passed"], true, "{t}");
    let file = dir.join("run_7.mcap");
    let r = edan(&["replay", file.to_str().unwrap(), "--verify"]);
    assert!(r.status.success(), "the recorded run replays bit for bit: {}", text(&r));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_daemon_runs_without_a_simulator_on_the_loopback_backend_and_its_recording_verifies() {
    let ns = format!("lb{}", std::process::id());
    let rec = tmp("loopback.mcap");
    let o = edan(&[
        "daemon",
        "--backend",
        "loopback",
        "--namespace",
        &ns,
        "--pace",
        "0",
        "--max-ticks",
        "500",
        "--record",
        rec.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("backend loopback"), "{}", text(&o));
    let o = edan(&["replay", rec.to_str().unwrap(), "--verify", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    assert!(text(&o).contains("\"identical\":true") && text(&o).contains("\"ticks\":500"), "{}", text(&o));
    // The simulator's options are refused on a backend that has no world.
    let o = edan(&["daemon", "--backend", "loopback", "--namespace", &ns, "--scene", "x.toml"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("--scene"), "{}", text(&o));
    std::fs::remove_file(&rec).ok();
}

#[test]
fn every_pointer_to_help_in_a_refusal_exists() {
    use edan_runtime::access::Refusal;
    let mut pointers = 0;
    for r in [Refusal::BadMac, Refusal::Stale, Refusal::Replayed] {
        // Every `edan …` command a refusal names must run.
        for cmd in r.text().split('`').skip(1).step_by(2).filter(|c| c.starts_with("edan ")) {
            let args: Vec<&str> = cmd.split_whitespace().skip(1).collect();
            let o = edan(&args);
            assert_eq!(o.status.code(), Some(0), "`{cmd}` named by {r:?}: {}", text(&o));
            pointers += 1;
        }
    }
    assert!(pointers > 0, "the key refusal points to its help");
}

#[test]
fn the_manual_has_a_page_for_every_command() {
    let dir = tmp("man");
    let o = edan(&["man", dir.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    // Every command `edan --help` lists (but help) has its page, in roff.
    let help = text(&edan(&["--help"]));
    let cmds: Vec<String> = help
        .lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| l.starts_with("  "))
        .filter_map(|l| l.split_whitespace().next().map(str::to_string))
        .filter(|c| c != "help")
        .collect();
    assert!(cmds.len() >= 15, "{help}");
    for c in cmds.iter().map(|c| format!("edan-{c}.1")).chain(["edan.1".to_string(), "edan-sim-run.1".to_string()]) {
        let page = std::fs::read_to_string(dir.join(&c)).unwrap_or_else(|e| panic!("{c}: {e}"));
        assert!(page.contains(".TH"), "{c} is a man page");
    }
    assert!(std::fs::read_to_string(dir.join("edan-sweep.1")).unwrap().contains("shard"), "options are documented");
    std::fs::remove_dir_all(&dir).ok();
}

/// `src` rewritten with topic `from` renamed `to` (same schemas, messages, metadata).
fn rename_channel(src: &Path, dst: &Path, from: &str, to: &str) {
    rewrite(src, dst, from, to, mcap::Compression::Lz4)
}

/// `src` rewritten into chunks compressed with `compression`, topic `from` renamed `to`.
fn rewrite(src: &Path, dst: &Path, from: &str, to: &str, compression: mcap::Compression) {
    let buf = std::fs::read(src).unwrap();
    let mut w = mcap::WriteOptions::new()
        .compression(Some(compression))
        .create(std::io::BufWriter::new(std::fs::File::create(dst).unwrap()))
        .unwrap();
    for r in mcap::read::LinearReader::new(&buf).unwrap() {
        if let Ok(mcap::records::Record::Metadata(m)) = r {
            w.write_metadata(&m).unwrap();
        }
    }
    let mut ids = std::collections::BTreeMap::new();
    for m in mcap::MessageStream::new(&buf).unwrap() {
        let m = m.unwrap();
        let id = *ids.entry(m.channel.id).or_insert_with(|| {
            let schema = m.channel.schema.as_ref().map(|s| w.add_schema(&s.name, &s.encoding, &s.data).unwrap()).unwrap_or(0);
            let topic = if m.channel.topic == from { to } else { m.channel.topic.as_str() };
            w.add_channel(schema, topic, &m.channel.message_encoding, &m.channel.metadata).unwrap()
        });
        let h = mcap::records::MessageHeader { channel_id: id, sequence: m.sequence, log_time: m.log_time, publish_time: m.publish_time };
        w.write_to_known_channel(&h, &m.data).unwrap();
    }
    w.finish().unwrap();
}

#[test]
fn a_recording_without_a_channel_the_readers_need_is_refused_naming_it() {
    let rec = tmp("rename-src.mcap");
    let o = edan(&["sim", "run", asset("scenarios/manual_drive.toml").to_str().unwrap(), "--record", rec.to_str().unwrap()]);
    assert!(o.status.code().is_some(), "{}", text(&o));
    // The copy with every channel kept reads like the original (the test's writer is sound).
    let same = tmp("rename-same.mcap");
    rename_channel(&rec, &same, "/none", "/none");
    let o = edan(&["replay", same.to_str().unwrap(), "--verify", "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let renamed = tmp("rename-state.mcap");
    rename_channel(&rec, &renamed, "/state", "/state_v2");
    for args in [vec!["report", renamed.to_str().unwrap()], vec!["replay", renamed.to_str().unwrap(), "--verify"]] {
        let o = edan(&args);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {t}");
        assert!(t.contains("no messages on /state") && t.contains("/state_v2"), "{args:?}: {t}");
        assert!(!t.contains("verified"), "{args:?}: {t}");
    }
    let o = edan(&["report", renamed.to_str().unwrap(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["missing"][0], "/state", "{v}");
    // zstd chunks (the Python mcap writer's default) read like lz4 ones: the copy replays bit
    // for bit and reports the same metrics, as a whole file.
    let zstd = tmp("rewritten-zstd.mcap");
    rewrite(&rec, &zstd, "/none", "/none", mcap::Compression::Zstd);
    let o = edan(&["replay", zstd.to_str().unwrap(), "--verify"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let report = |f: &Path| {
        let o = edan(&["report", f.to_str().unwrap(), "--json"]);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        v["metrics"].clone()
    };
    assert_eq!(report(&zstd), report(&rec));
    for f in [rec, same, renamed, zstd] {
        std::fs::remove_file(f).ok();
    }
}

#[test]
fn odometry_calibration_from_measurements_taken_by_hand() {
    // A chair that drove 5 m by its odometry, 5.05 m on the floor ending 5 cm to the left
    // (its right tyre the larger), and turned 710° where the odometry said 720°.
    let o = edan(&[
        "calibrate",
        "odometry",
        "--straight-odometry",
        "5.0",
        "--straight-floor",
        "5.05,0.05",
        "--spin-odometry",
        "720",
        "--spin-floor",
        "710",
        "--json",
    ]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {t}"));
    let w: Vec<f64> = v["wheel_radius_scale"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
    let (track, l) = (v["track_scale"].as_f64().unwrap(), v["track_m"].as_f64().unwrap());
    // The arc on the chord (5.05, 0.05), over the odometry's 5 m, is the mean radius factor;
    // the heading it turned (twice the chord's angle), times the track over 5 m, the difference.
    let th = 2.0 * 0.05f64.atan2(5.05);
    let arc = 5.05f64.hypot(0.05) * (0.5 * th) / (0.5 * th).sin();
    assert!((0.5 * (w[0] + w[1]) - arc / 5.0).abs() < 1e-6, "{w:?}");
    assert!((w[0] - w[1] - th * l / 5.0).abs() < 1e-6, "{w:?}");
    assert!((track - 720.0 / 710.0 * 0.5 * (w[0] + w[1])).abs() < 1e-6, "{track}");
    assert!(v["toml"].as_str().unwrap().contains("[hardware.odometry]"));
    // Readings no run gives are refused, naming what is wrong.
    for (args, needle) in [
        (vec!["--straight-odometry", "5", "--straight-floor", "5,0", "--spin-odometry", "720", "--spin-floor", "-700"], "opposite"),
        (vec!["--straight-odometry", "0.3", "--straight-floor", "0.3,0", "--spin-odometry", "720", "--spin-floor", "700"], "1 m"),
        (vec!["--straight-odometry", "5", "--straight-floor", "5", "--spin-odometry", "720", "--spin-floor", "700"], "--straight-floor"),
        (vec!["--straight-odometry", "5", "--straight-floor", "6.5,0", "--spin-odometry", "720", "--spin-floor", "700"], "10 %"),
    ] {
        let mut a = vec!["calibrate", "odometry"];
        a.extend(args);
        let o = edan(&a);
        let t = text(&o);
        assert_eq!(o.status.code(), Some(2), "{a:?}: {t}");
        assert!(t.contains(needle), "{a:?} names {needle}: {t}");
    }
}

#[test]
fn chair_calibration_prints_the_input_map_for_the_configuration() {
    let o = edan(&["calibrate", "chair", "--typical-plant", "--seed", "3", "--json"]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {t}"));
    let toml = v["toml"].as_str().unwrap();
    assert!(toml.starts_with("[hardware.chair_map]"), "{toml}");
    // What it prints is what a configuration accepts, value for value.
    let table: toml::Table = toml::from_str(toml).unwrap();
    let m = &table["hardware"]["chair_map"];
    for k in ["deadband", "shaping_exponent", "max_forward", "max_reverse", "max_turn", "turn_at_max_speed"] {
        let (a, b) = (m[k].as_float().unwrap(), v["chair_map"][k].as_f64().unwrap());
        assert!((a - b).abs() < 1e-4, "{k}: {a} in the TOML, {b} identified");
    }
    // The chair's truth is printed beside it for comparison (its full-scale speed found within
    // the wheel loops' 5 % droop), and its levels.
    let (f, tf) = (v["chair_map"]["max_forward"].as_f64().unwrap(), v["truth"]["max_forward"].as_f64().unwrap());
    assert!((0.95..=1.01).contains(&(f / tf)), "{f} vs {tf}");
    assert!(v["levels"].as_array().unwrap().len() > 20);
    // A configuration that does not exist is named.
    let o = edan(&["calibrate", "chair", "--config", "/nonexistent/edan.toml"]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("/nonexistent/edan.toml"), "{}", text(&o));
}

#[test]
fn odometry_calibration_by_hand_composes_with_the_calibration_the_readings_were_taken_with() {
    // The same readings as above, taken on a chair whose configuration already carries a
    // calibration: the odometry read was scaled by it, so the result is its product with the
    // readings' factors, and the track the readings are reduced with is the calibrated one.
    // The packaged configuration elsewhere: its relative paths made absolute.
    let dir = asset("").canonicalize().unwrap().display().to_string();
    let toml = std::fs::read_to_string(asset("edan.toml"))
        .unwrap()
        .replace("\"edan.urdf\"", &format!("\"{dir}/edan.urdf\""))
        .replace("\"tasks/", &format!("\"{dir}/tasks/"))
        .replace("\"scenes/", &format!("\"{dir}/scenes/"))
        + "\n[hardware.odometry]\nwheel_radius_scale = [1.01, 0.99]\ntrack_scale = 1.02\n";
    let cfg = tmp("calibrated.toml");
    std::fs::write(&cfg, toml).unwrap();
    let args = ["--straight-odometry", "5.0", "--straight-floor", "5.05,0.05", "--spin-odometry", "720", "--spin-floor", "710", "--json"];
    let run = |extra: &[&str]| -> serde_json::Value {
        let mut a = vec!["calibrate", "odometry"];
        a.extend(extra);
        a.extend(args);
        let o = edan(&a);
        assert!(o.status.success(), "{}", text(&o));
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let (plain, on) = (run(&[]), run(&["--config", cfg.to_str().unwrap()]));
    assert!((on["track_m"].as_f64().unwrap() / plain["track_m"].as_f64().unwrap() - 1.02).abs() < 1e-9);
    let w = |v: &serde_json::Value, k: usize| v["wheel_radius_scale"][k].as_f64().unwrap();
    // The mean radius factor does not depend on the track; each tyre composes with its own.
    let mean = |v: &serde_json::Value, s: [f64; 2]| 0.5 * (w(v, 0) / s[0] + w(v, 1) / s[1]);
    assert!((mean(&on, [1.01, 0.99]) - mean(&plain, [1.0, 1.0])).abs() < 1e-9, "{on} vs {plain}");
    std::fs::remove_file(cfg).ok();
}
