//! The composed controller's tick allocates nothing (counting global allocator), in every
//! mode, with mode switches, head-switch presses and an estop and reset among the ticks.
//! Only the controller's tick is counted: the simulator and the test harness allocate.

use edan_hw::{InputFrame, SensorFrame};
use edan_runtime::backend::Backend;
use edan_runtime::perception::Perception;
use edan_runtime::*;
use edan_scenario::{LoadedScenario, SimBackend};

#[global_allocator]
static GLOBAL: edan_test_support::CountingAllocator = edan_test_support::CountingAllocator;

/// The counter sees an allocation made while counting (so a zero below means something);
/// the count so far.
fn counter_works() -> usize {
    edan_test_support::assert_counter_works();
    edan_test_support::allocations()
}

#[test]
fn the_controller_tick_allocates_nothing() {
    let base = counter_works();
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenarios/manual_drive.toml");
    let sc = LoadedScenario::load(p).unwrap();
    let mut ctl = sc.controller().unwrap();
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
    let mut last = base;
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
        edan_test_support::counting(k > 5); // the first ticks latch the start pose
        let cmd = *ctl.tick(&s, &i, &ev);
        edan_test_support::counting(false);
        if std::env::var("EDAN_DEBUG_ALLOC").is_ok() && edan_test_support::allocations() != last {
            println!(
                "tick {k}: {} allocations, mode {} safety {}",
                edan_test_support::allocations() - last,
                ctl.state.mode,
                ctl.state.safety
            );
            last = edan_test_support::allocations();
        }
        counted_ticks += (k > 5) as u64;
        modes.insert(ctl.state.mode);
        be.write(&cmd).unwrap();
        be.step();
    }
    let n = edan_test_support::allocations() - base;
    println!("{n} allocations in {counted_ticks} ticks through modes {modes:?}");
    assert_eq!(modes.len(), 5, "every mode was exercised: {modes:?}");
    assert_eq!(n, 0, "the controller's tick allocated");
}

#[test]
fn the_door_task_allocates_nothing_in_any_of_its_states() {
    let base = counter_works();
    // Perception runs beside the tick (the executor's job) and is not counted; every task
    // state's tick and every transition is.
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenarios/door.toml");
    let sc = LoadedScenario::load(p).unwrap();
    let mut ctl = sc.controller().unwrap();
    let mut be = SimBackend::new(sc.scene.clone(), 1).unwrap();
    let mut perception = Perception::inline(Default::default());
    let spec = &sc.config.task_specs[0];
    let axes_in = |state: &str| match state {
        "reach" => [-0.3, 0.9, 0.3],
        "press" => [0.0, 0.0, -1.0],
        "insert" | "open" | "push" | "tuck" | "pass" | "behind" | "touch" | "close" | "press_shut" => [1.0, 0.0, 0.0],
        _ => [0.0; 3],
    };
    let mut states = std::collections::BTreeSet::new();
    let (mut s, mut i) = (SensorFrame::default(), InputFrame::default());
    for k in 0..150_000u64 {
        let st = ctl.state;
        let name = if st.task_state > 0 { spec.state[st.task_state as usize - 1].name.as_str() } else { "" };
        states.insert(name.to_string());
        be.robot.set_input(axes_in(name));
        be.read(&mut s, &mut i).unwrap();
        let mut ev = EventFrame { stamp: s.stamp, ..Default::default() };
        if k == 500 {
            ev.push(Event::new(EventKind::TaskStart, 1));
        }
        edan_test_support::counting(k > 5);
        let cmd = *ctl.tick(&s, &i, &ev);
        edan_test_support::counting(false);
        be.write(&cmd).unwrap();
        be.step();
        // The executor's perception path (allocating, not counted).
        if perception.wants_image(&ctl) && be.depth_ready() {
            let mut img = edan_hw::DepthImage::boxed();
            if be.read_depth(&mut img).unwrap() {
                perception.offer(&ctl, &img);
                if let Some(d) = perception.take() {
                    ctl.set_door(&d);
                }
            }
        }
        if ctl.state.task_outcome != 0 {
            let end = ctl.state.task_state as usize;
            states.insert(spec.state[end - 1].name.clone());
            break;
        }
    }
    let n = edan_test_support::allocations() - base;
    println!("{n} allocations through task states {states:?}");
    for must in [
        "detect",
        "approach",
        "look",
        "align",
        "reach",
        "grasp",
        "press",
        "open",
        "push",
        "pass",
        "onward",
        "point",
        "behind",
        "close",
        "press_shut",
        "leave",
        "done",
    ] {
        assert!(states.contains(must), "the run reached {must}: {states:?}");
    }
    assert_eq!(n, 0, "the controller's tick allocated in the door task");
}

/// The protection's binding path: a user driving the hand at full input toward the person
/// (manual-arm, then whole-body). The distance checks and the torque and target barriers
/// allocate nothing; in whole-body mode the chair-stop barrier of the safety QP binds too,
/// and clarabel allocates once per solve (its timers; twice on the first): counted and
/// bounded here.
#[test]
fn the_protection_allocates_nothing_when_it_binds() {
    let base = counter_works();
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenarios/protect_chest.toml");
    let sc = LoadedScenario::load(p).unwrap();
    let mut ctl = sc.controller().unwrap();
    let mut be = SimBackend::new(sc.scene.clone(), 1).unwrap();
    let (mut s, mut i) = (SensorFrame::default(), InputFrame::default());
    let (mut binding, mut allocs_whole_body) = (0u64, 0usize);
    let mut manual_allocs = 0usize;
    let mut solves_before = 0;
    let mut last_solves = 0;
    for k in 0..30_000u64 {
        if k == 20_000 {
            solves_before = ctl.safety_solves();
        }
        be.robot.set_input([-1.0, 1.0, -0.3]);
        be.read(&mut s, &mut i).unwrap();
        let mut ev = EventFrame { stamp: s.stamp, ..Default::default() };
        if k == 10 {
            ev.push(Event::new(EventKind::SetMode, Mode::ManualArm as u8));
        }
        if k == 20_000 {
            ev.push(Event::new(EventKind::SetMode, Mode::WholeBody as u8));
        }
        let before = edan_test_support::allocations();
        edan_test_support::counting(k > 5);
        let cmd = *ctl.tick(&s, &i, &ev);
        edan_test_support::counting(false);
        let n = edan_test_support::allocations() - before;
        if k >= 20_000 && std::env::var("EDAN_DEBUG_ALLOC").is_ok() && n != (ctl.safety_solves() - last_solves) as usize {
            println!("tick {k}: {n} allocations, {} solves", ctl.safety_solves() - last_solves);
        }
        last_solves = ctl.safety_solves();
        let o = &ctl.protection().out;
        if o.active > 0 || o.target_limited {
            binding += 1;
        }
        if k < 20_000 {
            manual_allocs += n;
        } else {
            allocs_whole_body += n;
        }
        be.write(&cmd).unwrap();
        be.step();
    }
    let _ = base;
    let solves = ctl.safety_solves() - solves_before;
    println!(
        "{binding} ticks with the protection binding; manual-arm: {manual_allocs} allocations; whole-body: {allocs_whole_body} allocations in {solves} safety QP solves"
    );
    assert!(binding > 1000, "the barrier bound ({binding} ticks)");
    assert_eq!(manual_allocs, 0, "the distance checks and barriers allocated");
    // One per solve (clarabel's timers), and one more on the controller's first solve.
    assert!(solves > 1000, "the chair-stop barrier bound ({solves} solves)");
    assert!(allocs_whole_body as u64 <= solves + 1, "at most one allocation per safety QP solve");
}

/// The unexpected-contact stop's path: the hand driven into a cabinet until the check trips,
/// the stop (the target backed off and held in the room, the chair neutral) and the hold
/// after it allocate nothing.
#[test]
fn the_contact_stop_allocates_nothing() {
    let base = counter_works();
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenarios/contact_hand.toml");
    let sc = LoadedScenario::load(p).unwrap();
    let mut ctl = sc.controller().unwrap();
    let mut be = SimBackend::new(sc.scene.clone(), 1).unwrap();
    let (mut s, mut i) = (SensorFrame::default(), InputFrame::default());
    let mut stopped_at = None;
    for k in 0..5000u64 {
        be.robot.set_input([1.0, 0.0, 0.0]);
        be.read(&mut s, &mut i).unwrap();
        let mut ev = EventFrame { stamp: s.stamp, ..Default::default() };
        if k == 10 {
            ev.push(Event::new(EventKind::SetMode, Mode::ManualArm as u8));
        }
        edan_test_support::counting(k > 5);
        let cmd = *ctl.tick(&s, &i, &ev);
        edan_test_support::counting(false);
        if ctl.state.contact_stop != 0 && stopped_at.is_none() {
            stopped_at = Some(k);
        }
        be.write(&cmd).unwrap();
        be.step();
    }
    let n = edan_test_support::allocations() - base;
    println!("contact stop at tick {stopped_at:?}; {n} allocations");
    assert!(stopped_at.is_some_and(|k| k < 4500), "the contact stop came: {stopped_at:?}");
    assert_eq!(n, 0, "the contact check and stop allocated");
}
