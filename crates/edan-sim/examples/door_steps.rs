//! Step the packaged door scene N times (default 5000) with the chair driving: a profiling
//! target (`valgrind --tool=callgrind target/release/examples/door_steps`).
use edan_sim::scene::Scene;
use edan_sim::world::SimWorld;

fn main() {
    let n: usize = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(5000);
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/door.toml");
    let mut s = Scene::load(p).expect("door scene");
    s.camera.enabled = false;
    let mut w = SimWorld::new(s).expect("world");
    w.analog_volts = w.scene.analog_port.command_to_volts([0.3, 0.1]).0;
    let t = std::time::Instant::now();
    for _ in 0..n {
        w.step();
    }
    println!("{n} steps, {:.1} us/step", t.elapsed().as_secs_f64() * 1e6 / n as f64);
}
