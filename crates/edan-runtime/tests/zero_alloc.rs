//! The composed controller's tick allocates nothing (counting global allocator), in every
//! mode, with mode switches, head-switch presses and an estop and reset among the ticks.
//! Only the controller's tick is counted: the simulator and the test harness allocate.

use edan_hw::{InputFrame, SensorFrame};
use edan_runtime::backend::{Backend, SimBackend};
use edan_runtime::scenario::{LoadedScenario, arm_model};
use edan_runtime::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;
// Per thread: the tests of this file run in parallel, and each counts only its own ticks.
thread_local! {
    static COUNT: Cell<bool> = const { Cell::new(false) };
    static ALLOCS: Cell<usize> = const { Cell::new(0) };
}

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNT.with(|c| c.get()) {
            ALLOCS.with(|a| a.set(a.get() + 1));
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if COUNT.with(|c| c.get()) {
            ALLOCS.with(|a| a.set(a.get() + 1));
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

/// The counter sees an allocation made while counting (so a zero below means something).
fn counter_works() {
    COUNT.with(|c| c.set(true));
    let v = std::hint::black_box(vec![1u8; 3]);
    COUNT.with(|c| c.set(false));
    drop(v);
    assert_eq!(ALLOCS.with(|a| a.replace(0)), 1, "the counting allocator counts");
}

#[test]
fn the_controller_tick_allocates_nothing() {
    counter_works();
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenarios/manual_drive.toml");
    let sc = LoadedScenario::load(p).unwrap();
    let mut ctl = Controller::new(arm_model(&sc.scene).unwrap(), sc.config.control, HardwareInfo::from_scene(&sc.scene), 20).unwrap();
    let mut be = SimBackend::new(sc.scene.clone(), 1).unwrap();
    let (mut s, mut i) = (SensorFrame::default(), InputFrame::default());
    let plan: [(u64, Option<Event>); 8] = [
        (10, Some(Event::new(EventKind::SetMode, Mode::WholeBody as u8))),
        (1500, Some(Event::new(EventKind::SetMode, Mode::Following as u8))),
        (2500, Some(Event::new(EventKind::SetMode, Mode::ManualArm as u8))),
        (3000, Some(Event::new(EventKind::HeadSwitch, 0))),
        (3500, Some(Event::new(EventKind::HeadSwitch, 0))),
        (4500, Some(Event::new(EventKind::Estop, 0))),
        (4600, Some(Event::new(EventKind::Reset, 0))),
        (4700, Some(Event::new(EventKind::SetMode, Mode::ManualBase as u8))),
    ];
    let mut counted_ticks = 0;
    let mut last = 0;
    let mut modes = std::collections::BTreeSet::new();
    for k in 0..5500u64 {
        be.robot.set_input(if k < 4400 { [0.8, 0.3, 0.2] } else { [0.5, -0.5, 0.0] });
        be.robot.set_head_switch((3200..3260).contains(&k));
        be.hand_force = if (1600..2200).contains(&k) { [25.0, 0.0, 0.0] } else { [0.0; 3] };
        be.read(&mut s, &mut i).unwrap();
        let mut ev = EventFrame { stamp: s.stamp, ..Default::default() };
        for (t, e) in &plan {
            if *t == k {
                ev.push(e.unwrap());
            }
        }
        COUNT.with(|c| c.set(k > 5)); // the first ticks latch the start pose
        let cmd = *ctl.tick(&s, &i, &ev);
        COUNT.with(|c| c.set(false));
        if std::env::var("EDAN_DEBUG_ALLOC").is_ok() && ALLOCS.with(|a| a.get()) != last {
            println!("tick {k}: {} allocations, mode {} safety {}", ALLOCS.with(|a| a.get()) - last, ctl.state.mode, ctl.state.safety);
            last = ALLOCS.with(|a| a.get());
        }
        counted_ticks += (k > 5) as u64;
        modes.insert(ctl.state.mode);
        be.write(&cmd).unwrap();
        be.step();
    }
    let n = ALLOCS.with(|a| a.get());
    println!("{n} allocations in {counted_ticks} ticks through modes {modes:?}");
    assert_eq!(modes.len(), 5, "every mode was exercised: {modes:?}");
    assert_eq!(n, 0, "the controller's tick allocated");
}

#[test]
fn the_door_task_allocates_nothing_in_any_of_its_states() {
    counter_works();
    // Perception runs beside the tick (the executor's job) and is not counted; every task
    // state's tick and every transition is.
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenarios/door.toml");
    let sc = LoadedScenario::load(p).unwrap();
    let ctl = Controller::new(arm_model(&sc.scene).unwrap(), sc.config.control, HardwareInfo::from_scene(&sc.scene), 20)
        .unwrap()
        .with_tasks(&sc.config.task_specs);
    let be = SimBackend::new(sc.scene.clone(), 1).unwrap();
    let mut ex = edan_runtime::executor::Executor::new(ctl, Box::new(be), None);
    let spec = &sc.config.task_specs[0];
    let axes_in = |state: &str| match state {
        "reach" => [-0.3, 0.9, 0.3],
        "press" => [0.0, 0.0, -1.0],
        "insert" | "open" | "tuck" | "pass" | "behind" | "touch" | "close" | "press_shut" => [1.0, 0.0, 0.0],
        _ => [0.0; 3],
    };
    let mut states = std::collections::BTreeSet::new();
    let (mut s, mut i) = (SensorFrame::default(), InputFrame::default());
    for k in 0..150_000u64 {
        let st = ex.ctl.state;
        let name = if st.task_state > 0 { spec.state[st.task_state as usize - 1].name.as_str() } else { "" };
        states.insert(name.to_string());
        let be = ex.backend.as_sim().unwrap();
        be.robot.set_input(axes_in(name));
        ex.backend.read(&mut s, &mut i).unwrap();
        let mut ev = EventFrame { stamp: s.stamp, ..Default::default() };
        if k == 500 {
            ev.push(Event::new(EventKind::TaskStart, 1));
        }
        COUNT.with(|c| c.set(k > 5));
        let cmd = *ex.ctl.tick(&s, &i, &ev);
        COUNT.with(|c| c.set(false));
        ex.backend.write(&cmd).unwrap();
        ex.backend.step();
        // The executor's perception path (allocating, not counted).
        if ex.ctl.wants_door() && ex.backend.depth_due() {
            let mut img = edan_hw::DepthImage::boxed();
            if ex.backend.read_depth(&mut img).unwrap() {
                ex.offer_depth(&img);
                let pending = ex.take_door_detection();
                if let Some(d) = pending {
                    ex.ctl.set_door(&d);
                }
            }
        }
        if ex.ctl.state.task_outcome != 0 {
            let end = ex.ctl.state.task_state as usize;
            states.insert(spec.state[end - 1].name.clone());
            break;
        }
    }
    let n = ALLOCS.with(|a| a.get());
    println!("{n} allocations through task states {states:?}");
    for must in
        ["detect", "align", "reach", "grasp", "press", "open", "pass", "onward", "point", "behind", "close", "press_shut", "leave", "done"]
    {
        assert!(states.contains(must), "the run reached {must}: {states:?}");
    }
    assert_eq!(n, 0, "the controller's tick allocated in the door task");
}
