//! The composed controller's tick allocates nothing (counting global allocator), in every
//! mode, with mode switches, head-switch presses and an estop and reset among the ticks.
//! Only the controller's tick is counted: the simulator and the test harness allocate.

use edan_hw::{InputFrame, SensorFrame};
use edan_runtime::backend::{Backend, SimBackend};
use edan_runtime::scenario::{LoadedScenario, arm_model};
use edan_runtime::*;
use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

struct Counting;
static ALLOCS: AtomicUsize = AtomicUsize::new(0);
static COUNT: AtomicBool = AtomicBool::new(false);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        if COUNT.load(Ordering::SeqCst) {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        if COUNT.load(Ordering::SeqCst) {
            ALLOCS.fetch_add(1, Ordering::SeqCst);
        }
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn the_controller_tick_allocates_nothing() {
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
        COUNT.store(k > 5, Ordering::SeqCst); // the first ticks latch the start pose
        let cmd = *ctl.tick(&s, &i, &ev);
        COUNT.store(false, Ordering::SeqCst);
        if std::env::var("EDAN_DEBUG_ALLOC").is_ok() && ALLOCS.load(Ordering::SeqCst) != last {
            println!("tick {k}: {} allocations, mode {} safety {}", ALLOCS.load(Ordering::SeqCst) - last, ctl.state.mode, ctl.state.safety);
            last = ALLOCS.load(Ordering::SeqCst);
        }
        counted_ticks += (k > 5) as u64;
        modes.insert(ctl.state.mode);
        be.write(&cmd).unwrap();
        be.step();
    }
    let n = ALLOCS.load(Ordering::SeqCst);
    println!("{n} allocations in {counted_ticks} ticks through modes {modes:?}");
    assert_eq!(modes.len(), 5, "every mode was exercised: {modes:?}");
    assert_eq!(n, 0, "the controller's tick allocated");
}
