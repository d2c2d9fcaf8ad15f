//! Step time of the simulated arm alone and of the full door scene, at 1 ms steps.
//! `cargo bench -p edan-sim --bench sim`; the MuJoCo side is `scripts/bench_mujoco.py`.

use criterion::{Criterion, criterion_group, criterion_main};
use edan_sim::arm_bench::ArmBench;
use edan_sim::scene::Scene;
use edan_sim::world::SimWorld;

fn scene(camera: bool) -> Scene {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes/door.toml");
    let mut s = Scene::load(p).unwrap();
    s.camera.enabled = camera;
    s
}

fn bench(c: &mut Criterion) {
    let q0 = [0.3, 0.4, -0.2, 0.9, 0.1, -0.7, 0.5, 0.2];
    let mut arm = ArmBench::new(&q0, 1e-3).unwrap();
    c.bench_function("arm_alone_step", |b| b.iter(|| arm.step(&[0.5; 8])));
    // The door scene: chair driving slowly towards the door, arm braked, door latched.
    let mut w = SimWorld::new(scene(false)).unwrap();
    w.analog_volts = w.scene.analog_port.command_to_volts([0.3, 0.1]).0;
    c.bench_function("door_scene_step", |b| b.iter(|| w.step()));
    let mut w = SimWorld::new(scene(true)).unwrap();
    w.step(); // the robot placed by a first step, as in a running scene
    let mut img = edan_hw::DepthImage::boxed();
    c.bench_function("depth_image_320x240", |b| {
        b.iter(|| {
            let x = w.chair_pose();
            if let Some(cam) = &mut w.camera {
                cam.render(&w.world, &x, &mut w.rng, edan_hw::Stamp::default(), &mut img);
            }
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
