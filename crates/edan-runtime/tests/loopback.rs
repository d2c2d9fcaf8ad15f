//! The robot program on a backend that is not the simulator: the daemon runs on the
//! loopback backend (commands echoed as states), takes a signed mode request and teleop
//! input over iceoryx2 as from the CLI, drives the echoed chair, and records a file that
//! replay verifies bit for bit from its own metadata: no scene anywhere.

use edan_runtime::config::{EdanConfig, default_config_path};
use edan_runtime::daemon::{self, DaemonOptions};
use edan_runtime::loopback::LoopbackBackend;
use edan_runtime::record::RunInfo;
use edan_runtime::services::{self, topic};
use edan_runtime::*;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

#[test]
fn the_daemon_runs_on_the_loopback_backend_and_its_recording_replays() {
    let ns = format!("loop{}", std::process::id());
    let mut cfg = EdanConfig::load(default_config_path().unwrap()).unwrap();
    cfg.daemon.namespace = ns.clone();
    let (urdf, path) = cfg.read_urdf().unwrap();
    let params = Controller::from_config(&cfg, &urdf, &path.display().to_string()).unwrap().platform_params();
    let be = LoopbackBackend::from_config(&cfg, params).unwrap();
    let rec = std::env::temp_dir().join(format!("edan_loopback_{}.mcap", std::process::id()));
    let opts = DaemonOptions {
        config: cfg,
        record: Some(rec.clone()),
        realtime: false,
        pace: 1.0,
        max_ticks: Some(4000),
        run_info: RunInfo { backend: "loopback".into(), ..Default::default() },
        live: None,
        format: Default::default(),
    };
    static STOP: AtomicBool = AtomicBool::new(false);
    let daemon = std::thread::spawn(move || daemon::run(opts, be, None, None, &STOP));
    // The CLI's side: wait for the key, ask for manual-base, then drive forward.
    let t0 = Instant::now();
    let key = loop {
        if let Ok(k) = access::read_key(&ns) {
            break k;
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "the daemon did not start");
        std::thread::sleep(Duration::from_millis(20));
    };
    let node = services::node(&ns, "loopback-test").unwrap();
    let client = services::control_service(&node, &ns).unwrap().client_builder().create().unwrap();
    let pending = client.send_copy(ControlRequest::new(Event::new(EventKind::SetMode, Mode::ManualBase as u8)).signed(Some(&key))).unwrap();
    let reply = loop {
        if let Some(r) = pending.receive().unwrap() {
            break *r.payload();
        }
        assert!(t0.elapsed() < Duration::from_secs(10), "no reply");
        std::thread::sleep(Duration::from_millis(5));
    };
    assert_eq!(reply.accepted, 1, "{}", reply.reason());
    let input = services::publisher::<TeleopFrame>(&node, &ns, topic::INPUT).unwrap();
    let t1 = Instant::now();
    while t1.elapsed() < Duration::from_millis(1500) {
        let f = edan_hw::InputFrame { axes: [0.6, 0.0, 0.0], valid: 1, ..Default::default() };
        input.send_copy(TeleopFrame::signed(f, Some(&key))).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    drop(input);
    drop(client);
    drop(node);
    let exit = daemon.join().unwrap().unwrap();
    let _ = services::cleanup_namespace(&ns);
    assert_eq!(exit.ticks, 4000);
    assert_eq!(exit.backend_errors.0, 0, "{}", exit.backend_errors.1);
    // What the loopback chair did is what the controller commanded.
    let r = replay::read(&exit.record.unwrap().path).unwrap();
    std::fs::remove_file(&rec).ok();
    assert_eq!(r.info.backend, "loopback");
    assert!(r.info.scene_toml.is_empty() && !r.info.urdf.is_empty(), "the recording carries the URDF, and no scene");
    assert!(r.truth.is_empty(), "no ground truth without a simulator");
    let manual = r.state.iter().filter(|s| s.mode == Mode::ManualBase as u8).count();
    let v_max = r.state.iter().map(|s| s.eta[0]).fold(0.0, f64::max);
    let x_end = r.state.last().unwrap().chair_pose[0];
    println!("{manual} ticks in manual-base, v max {v_max:.3} m/s, chair at x = {x_end:.3} m");
    assert!(manual > 2000, "manual-base for {manual} ticks");
    assert!(v_max > 0.2 && x_end > 0.2, "the echoed chair drove forward: v {v_max}, x {x_end}");
    // The deadman stopped it after the input ended.
    assert!(r.state.last().unwrap().eta[0].abs() < 0.02, "stopped after the input ended: {:?}", r.state.last().unwrap().eta);
    let v = replay::verify(&r).unwrap();
    assert!(v.divergence.is_none(), "{:?}", v.divergence);
    assert_eq!(v.ticks, 4000);
}
