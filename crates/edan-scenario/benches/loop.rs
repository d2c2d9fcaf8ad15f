//! The daemon's loop costs: iceoryx2 publish+receive of the loop's own payloads, a CLI
//! request round trip, the composed controller's tick, and the daemon's tick (executor +
//! services) on a backend that returns a fixed frame, whose difference is the daemon's
//! overhead beyond the control law. `cargo bench -p edan-scenario --bench loop` (it lives
//! here because its realistic frame comes from a simulated warm-up).

use criterion::{Criterion, criterion_group, criterion_main};
use edan_hw::{CommandFrame, InputFrame, SensorFrame};
use edan_runtime::backend::{Backend, BackendError};
use edan_runtime::executor::Executor;
use edan_runtime::services::{self, topic};
use edan_runtime::*;
use edan_scenario::{LoadedScenario, SimBackend};
use iceoryx2::prelude::*;
use std::hint::black_box;

/// A backend that returns one recorded frame forever (the simulator's cost excluded).
struct Fixed(SensorFrame, InputFrame);
impl Backend for Fixed {
    fn read(&mut self, s: &mut SensorFrame, i: &mut InputFrame) -> std::result::Result<(), BackendError> {
        self.0.stamp.tick += 1;
        *s = self.0;
        *i = InputFrame { stamp: s.stamp, ..self.1 };
        Ok(())
    }
    fn write(&mut self, _: &CommandFrame) -> std::result::Result<(), BackendError> {
        Ok(())
    }
}

fn pubsub_bench<T: ZeroCopySend + std::fmt::Debug + Copy + Default + 'static>(
    c: &mut Criterion,
    node: &Node<ipc::Service>,
    ns: &str,
    name: &str,
) {
    let p = services::publisher::<T>(node, ns, &format!("bench_{name}")).unwrap();
    let s = services::subscriber::<T>(node, ns, &format!("bench_{name}")).unwrap();
    let v = T::default();
    c.bench_function(&format!("iceoryx2 publish+receive {name} ({} B)", std::mem::size_of::<T>()), |b| {
        b.iter(|| {
            p.send_copy(black_box(v)).unwrap();
            black_box(*s.receive().unwrap().unwrap().payload());
        })
    });
}

fn bench(c: &mut Criterion) {
    let ns = format!("bench{}", std::process::id());
    let node = services::node(&ns, "bench").unwrap();
    pubsub_bench::<SensorFrame>(c, &node, &ns, "SensorFrame");
    pubsub_bench::<CommandFrame>(c, &node, &ns, "CommandFrame");
    pubsub_bench::<InputFrame>(c, &node, &ns, "InputFrame");
    pubsub_bench::<RobotState>(c, &node, &ns, "RobotState");

    // A CLI request: client → server → reply → client, one thread.
    let rr = services::control_service(&node, &ns).unwrap();
    let server = rr.server_builder().create().unwrap();
    let client = rr.client_builder().create().unwrap();
    c.bench_function("iceoryx2 request+reply ControlRequest/ControlReply", |b| {
        b.iter(|| {
            let pending = client.send_copy(ControlRequest::default()).unwrap();
            let req = server.receive().unwrap().unwrap();
            req.send_copy(ControlReply::accepted(1)).unwrap();
            drop(req);
            black_box(*pending.receive().unwrap().unwrap().payload());
        })
    });

    // The controller and the daemon's tick on a realistic frame (the chair and arm after
    // 2 s of whole-body motion).
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenarios/whole_body_reach.toml");
    let sc = LoadedScenario::load(p).unwrap();
    // Whole-body mode for 2 s from the start pose: returns the controller and the last frames.
    let warm = || warm_up(&sc.scene, sc.controller().unwrap(), [1.0, 0.0, 0.0], Mode::WholeBody, 2000);
    let (mut ctl, s, i) = warm();
    let frame = s;
    let input = i;
    let ev = EventFrame::default();
    let mut s2 = frame;
    // The same warm-up for the executor's controller, so both benchmarks see one state.
    let (ctl2, _, _) = warm();
    c.bench_function("controller tick (whole-body mode)", |b| {
        b.iter(|| {
            s2.stamp.tick += 1;
            let mut i2 = input;
            i2.stamp = s2.stamp;
            black_box(ctl.tick(black_box(&s2), &i2, &ev));
        })
    });
    // The protection's cost: the same tick with the body model and the barrier off (the
    // paper's check only), and a tick where the barrier binds (manual-arm, the hand driven
    // at the chest for 20 s: the target held at the stop distance, the torque barrier active).
    let mut sc_off = sc.clone();
    sc_off.config.control.protection.enabled = false;
    let (mut off, _, _) = warm_up(&sc.scene, sc_off.controller().unwrap(), [1.0, 0.0, 0.0], Mode::WholeBody, 2000);
    let mut s3 = frame;
    c.bench_function("controller tick (whole-body mode), protection off", |b| {
        b.iter(|| {
            s3.stamp.tick += 1;
            let mut i3 = input;
            i3.stamp = s3.stamp;
            black_box(off.tick(black_box(&s3), &i3, &ev));
        })
    });
    // The contact check's cost: the same tick without it (the fast residual shares the
    // observer's terms; below every floor the check is one comparison per joint).
    let mut sc_nc = sc.clone();
    sc_nc.config.control.contact.enabled = false;
    let (mut nc, _, _) = warm_up(&sc.scene, sc_nc.controller().unwrap(), [1.0, 0.0, 0.0], Mode::WholeBody, 2000);
    let mut s5 = frame;
    c.bench_function("controller tick (whole-body mode), contact check off", |b| {
        b.iter(|| {
            s5.stamp.tick += 1;
            let mut i5 = input;
            i5.stamp = s5.stamp;
            black_box(nc.tick(black_box(&s5), &i5, &ev));
        })
    });
    let chest =
        LoadedScenario::load(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenarios/protect_chest.toml")).unwrap();
    let (mut bound, mut sb, ib) = warm_up(&chest.scene, chest.controller().unwrap(), [-1.0, 1.0, 0.0], Mode::ManualArm, 20_000);
    assert!(bound.protection().out.active > 0 || bound.protection().out.target_limited, "the barrier binds");
    c.bench_function("controller tick (manual-arm mode), protection binding", |b| {
        b.iter(|| {
            sb.stamp.tick += 1;
            let mut i4 = ib;
            i4.stamp = sb.stamp;
            black_box(bound.tick(black_box(&sb), &i4, &ev));
        })
    });
    let mut ex = Executor::new(ctl2, Fixed(frame, input), None);
    let state_pub = services::publisher::<RobotState>(&node, &ns, topic::STATE).unwrap();
    let sensor_pub = services::publisher::<SensorFrame>(&node, &ns, topic::SENSOR).unwrap();
    let command_pub = services::publisher::<CommandFrame>(&node, &ns, topic::COMMAND).unwrap();
    let input_sub = services::subscriber::<TeleopFrame>(&node, &ns, topic::INPUT).unwrap();
    c.bench_function("daemon tick: executor + services (controller included, simulator excluded)", |b| {
        b.iter(|| {
            let mut events = EventFrame::default();
            while let Ok(Some(r)) = server.receive() {
                let _ = r.send_copy(ControlReply::accepted(0));
            }
            while let Ok(Some(x)) = input_sub.receive() {
                black_box(*x.payload());
            }
            ex.tick(&mut events, None);
            state_pub.send_copy(ex.ctl.state).unwrap();
            sensor_pub.send_copy(ex.sensor).unwrap();
            command_pub.send_copy(ex.command).unwrap();
        })
    });
    drop(node);
    let _ = services::cleanup_namespace(&ns);
}

/// `ticks` ticks on the simulator of `scene` in `mode` (entered at the first tick) with the
/// input device held at `axes`: the controller and the last frames.
fn warm_up(
    scene: &edan_sim::scene::Scene,
    mut ctl: Controller,
    axes: [f64; 3],
    mode: Mode,
    ticks: u64,
) -> (Controller, SensorFrame, InputFrame) {
    let mut be = SimBackend::new(scene.clone(), 1).unwrap();
    let (mut s, mut i) = (SensorFrame::default(), InputFrame::default());
    be.robot.set_input(axes);
    for k in 0..ticks {
        be.read(&mut s, &mut i).unwrap();
        let mut ev = EventFrame::default();
        if k == 1 {
            ev.push(Event::new(EventKind::SetMode, mode as u8));
        }
        let cmd = *ctl.tick(&s, &i, &ev);
        be.write(&cmd).unwrap();
        be.step();
    }
    (ctl, s, i)
}

criterion_group!(benches, bench);
criterion_main!(benches);
