//! End-to-end latency from a teleop input to the actuator command: a daemon (lockstep at
//! real time, in-process simulator) runs on its own thread; this thread publishes a step of
//! the 3D input on `input`, as `edan teleop` does, and watches `state` for the first tick
//! whose command reflects it. Reports the latency in ticks (command tick minus
//! the last tick published before the input was sent) and in wall time.
//! `cargo run --release -p edan-scenario --example teleop_latency [-- TRIALS]`

use edan_hw::InputFrame;
use edan_runtime::config::{EdanConfig, default_config_path};
use edan_runtime::daemon::{self, DaemonOptions};
use edan_runtime::record::RunInfo;
use edan_runtime::services::{self, topic};
use edan_runtime::*;
use edan_scenario::SimBackend;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

fn main() {
    let trials: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(40);
    let ns = format!("lat{}", std::process::id());
    let mut cfg = EdanConfig::load(default_config_path().unwrap()).unwrap();
    cfg.daemon.namespace = ns.clone();
    let scene = default_config_path().unwrap().parent().unwrap().join("scenes/open_floor.toml");
    static STOP: AtomicBool = AtomicBool::new(false);
    let opts = DaemonOptions {
        config: cfg,
        record: None,
        realtime: false,
        pace: 1.0,
        max_ticks: None,
        run_info: RunInfo { backend: "sim".into(), ..Default::default() },
        live: None,
        format: Default::default(),
    };
    let scene = edan_sim::scene::Scene::load(scene).unwrap();
    let be = SimBackend::new(scene, 1).unwrap();
    let d = std::thread::spawn(move || daemon::run(opts, be, Some(SimBackend::ground_truth), None, &STOP));
    std::thread::sleep(Duration::from_millis(1500));
    let node = services::node(&ns, "latency").unwrap();
    let input = services::publisher::<TeleopFrame>(&node, &ns, topic::INPUT).unwrap();
    let key = edan_runtime::access::read_key(&ns).unwrap();
    let state = services::subscriber::<RobotState>(&node, &ns, topic::STATE).unwrap();
    let client = services::control_service(&node, &ns).unwrap().client_builder().create().unwrap();
    let p = client.send_copy(ControlRequest::new(Event::new(EventKind::SetMode, Mode::ManualBase as u8)).signed(Some(&key))).unwrap();
    std::thread::sleep(Duration::from_millis(50));
    assert!(p.receive().unwrap().is_some_and(|r| r.payload().accepted == 1));
    let (mut ticks, mut wall) = (Vec::new(), Vec::new());
    for _ in 0..trials {
        // Zero input until the controller's reference is zero again.
        let mut before = 0;
        loop {
            input.send_copy(TeleopFrame::signed(InputFrame { valid: 1, ..Default::default() }, Some(&key))).unwrap();
            std::thread::sleep(Duration::from_millis(20));
            let mut last = None;
            while let Ok(Some(s)) = state.receive() {
                last = Some(*s.payload());
                before = s.payload().stamp.tick;
            }
            if last.is_some_and(|s| s.eta_ref[0] == 0.0) {
                break;
            }
        }
        // The last tick published before the step.
        while let Ok(Some(s)) = state.receive() {
            before = s.payload().stamp.tick;
        }
        let sent = Instant::now();
        input.send_copy(TeleopFrame::signed(InputFrame { axes: [0.8, 0.0, 0.0], valid: 1, ..Default::default() }, Some(&key))).unwrap();
        // The first tick whose command reflects it (its state's reference is non-zero; the
        // analog command of the same tick is computed from that reference).
        let seen = loop {
            match state.receive() {
                Ok(Some(s)) if s.payload().eta_ref[0] > 0.0 => break s.payload().stamp.tick,
                Ok(Some(_)) => {}
                _ => std::hint::spin_loop(),
            }
        };
        wall.push(sent.elapsed().as_secs_f64() * 1e6);
        ticks.push(seen.saturating_sub(before));
        input.send_copy(TeleopFrame::signed(InputFrame { valid: 1, ..Default::default() }, Some(&key))).unwrap();
    }
    ticks.sort();
    wall.sort_by(|a, b| a.partial_cmp(b).unwrap());
    let q = |v: &[f64], p: f64| v[((p * (v.len() - 1) as f64).round()) as usize];
    let tf: Vec<f64> = ticks.iter().map(|t| *t as f64).collect();
    println!(
        "teleop input → analog command over {trials} steps: ticks after the last published state p50 {} max {}; wall p50 {:.0} µs, p90 {:.0} µs, max {:.0} µs",
        q(&tf, 0.5),
        tf.last().unwrap(),
        q(&wall, 0.5),
        q(&wall, 0.9),
        wall.last().unwrap()
    );
    let p = client.send_copy(ControlRequest::new(Event::new(EventKind::Shutdown, 0))).unwrap();
    std::thread::sleep(Duration::from_millis(20));
    let _ = p.receive();
    let _ = d.join();
    drop((input, state, client, node));
    let _ = services::cleanup_namespace(&ns);
}
