//! Task state machines: the packaged door task is valid, malformed tasks are refused with
//! the key named, and the fixtures hold their geometry (a hand that follows its target
//! exactly stays on the line or the circle; the chair's own approach converges).

mod common;

use common::{door, one_state};
use edan_control::perception::{DoorModel, HingeSide};
use edan_control::task::*;
use edan_model::Se3;
use nalgebra::{Matrix3, Vector3};

fn door_task_text() -> String {
    std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/tasks/door.toml")).unwrap()
}

#[test]
fn the_packaged_door_task_is_valid_and_every_state_reachable() {
    let t = TaskSpec::parse(&door_task_text(), "door.toml").unwrap();
    assert_eq!(t.name, "door");
    for s in [
        "detect",
        "stow",
        "approach",
        "look",
        "align",
        "reach",
        "insert",
        "grasp",
        "press",
        "open",
        "release",
        "push",
        "tuck",
        "pass",
        "onward",
        "point",
        "behind",
        "touch",
        "close",
        "press_shut",
        "leave",
        "done",
    ] {
        assert!(t.state_index(s).is_some(), "state {s}");
    }
    assert_eq!(
        t.door,
        DoorModel { hinge_side: HingeSide::Right, grip_from_hinge: 0.789, grip_standoff: 0.08, grip_fraction: 0.7, lever_radius: 0.012 }
    );
}

#[test]
fn a_look_state_waits_for_a_fresh_detection_even_with_an_estimate_at_hand() {
    let plain = one_state(r#"{ kind = "carry" }"#, "auto", r#"{ kind = "stop" }"#, r#""detected""#);
    let look = plain.replacen("hand = \"open\"\n[[state.transition]]", "hand = \"open\"\nlook = true\n[[state.transition]]", 1);
    assert_ne!(look, plain);
    let d = door();
    let step = |run: &mut TaskRun, k: u64| {
        run.update(&TaskInput {
            tick: k,
            dt: 1e-3,
            x_fc: &Se3::identity(),
            p_hand: d.grip,
            axes: [0.0; 3],
            grasp: Grasp::Open,
            presses: 0,
            door: Some(&d),
            f_hand: Vector3::zeros(),
        });
        run.state_name().to_string()
    };
    // Without `look`, an estimate at hand is detection enough: the first update moves on.
    let mut run = TaskRun::new(TaskSpec::parse(&plain, "t").unwrap(), d.grip);
    assert_eq!(step(&mut run, 0), "end");
    assert!(!run.wants_look());
    // With it, the state asks for a fresh look and waits for it.
    let mut run = TaskRun::new(TaskSpec::parse(&look, "t").unwrap(), d.grip);
    for k in 0..500 {
        assert_eq!(step(&mut run, k), "s", "tick {k}: left before a fresh detection");
        assert!(run.wants_look());
    }
    run.door_arrived();
    assert!(!run.wants_look());
    assert_eq!(step(&mut run, 500), "end");
    // An ended task asks for nothing.
    assert!(!run.wants_look());
}

#[test]
fn malformed_tasks_are_refused_naming_the_key() {
    let ok = one_state(r#"{ kind = "free" }"#, "project", r#"{ kind = "stop" }"#, r#"{ after = 1.0 }"#);
    TaskSpec::parse(&ok, "t.toml").unwrap();
    let err = |text: String| TaskSpec::parse(&text, "t.toml").unwrap_err().to_string();
    let has = |e: String, parts: &[&str]| {
        for p in parts {
            assert!(e.contains(p), "{e:?} should contain {p:?}");
        }
    };
    has(err(ok.replace("to = \"end\"", "to = \"nowhere\"")), &["t.toml", "transition[0].to", "nowhere"]);
    has(err(ok.replace("initial = \"s\"", "initial = \"x\"")), &["initial", "\"x\""]);
    has(err(ok.replace("speed = 0.1", "speed = -1.0")), &["speed"]);
    has(err(ok.replace("speed = 0.1", "speed = nan")), &["speed"]);
    has(err(ok.replace("map = \"project\"", "map = \"project\"\nspeed = 0.0")), &["state[0] (s).speed", "> 0"]);
    has(err(ok.replace("end = \"success\"", "end = \"success\"\n[[state.transition]]\nto = \"s\"\nwhen = \"holding\"")), &["end state"]);
    has(
        err(ok
            .replace("hand = \"open\"\n[[state.transition]]", "hand = \"open\"\nboundaries = [0.9, 0.8, -0.5, 0.5]\n[[state.transition]]")),
        &["boundaries"],
    );
    has(err(ok.replace("map = \"project\"", "map = \"sideways\"")), &["t.toml", "sideways"]);
    has(err(ok.replace("lead_max = 0.05", "lead_max = 0.05\ncolour = 1")), &["colour"]);
    has(err(ok.replace("lead_max = 0.05", "lead_max = 0.05\nback_off = -0.01")), &["t.toml", "back_off", "-0.01"]);
    has(err(ok.replace("lead_max = 0.05", "lead_max = 0.05\nback_off = inf")), &["back_off"]);
    // at_goal needs a goal; aligned needs the approach.
    has(err(one_state(r#"{ kind = "free" }"#, "project", r#"{ kind = "stop" }"#, "{ at_goal = 0.01 }")), &["at_goal"]);
    has(err(one_state(r#"{ kind = "free" }"#, "project", r#"{ kind = "stop" }"#, "{ aligned = [0.03, 0.02] }")), &["aligned"]);
    // A state that could wait forever: no timeout, no progress condition.
    let waits = one_state(r#"{ kind = "free" }"#, "project", r#"{ kind = "stop" }"#, r#""holding""#);
    TaskSpec::parse(&waits, "t.toml").unwrap();
    has(
        err(waits.replace("[[state.transition]]\nto = \"end\"\nwhen = { after = 1000.0 }\n", "")),
        &["state[0] (s).transition", "timeout", "stalled"],
    );
    // A state no transition leads to.
    let unreachable = format!(
        "{ok}[[state]]\nname = \"island\"\nfixture = {{ kind = \"hold\" }}\nplatform = {{ kind = \"stop\" }}\nhand = \"open\"\nend = \"failure\"\n"
    );
    has(err(unreachable), &["island", "unreachable"]);
    // stalled and progress need a fixture that measures progress; headings and hand axes are
    // directions.
    has(err(one_state(r#"{ kind = "hold" }"#, "project", r#"{ kind = "stop" }"#, "{ stalled = 1.0 }")), &["stalled"]);
    has(err(one_state(r#"{ kind = "free" }"#, "project", r#"{ kind = "stop" }"#, "{ progress = 0.1 }")), &["progress"]);
    has(
        err(one_state(
            r#"{ kind = "carry" }"#,
            "project",
            r#"{ kind = "approach", at = { frame = "door", at = [0.0, 1.0, 0.0] }, heading = { frame = "door", dir = [0.0, 0.0, 0.0] } }"#,
            "{ after = 1.0 }",
        )),
        &["platform.heading"],
    );
    has(
        err(ok.replace("map = \"project\"", "map = \"project\"\nhand_axis = { frame = \"floor\", dir = [0.0, 0.0, 0.0] }")),
        &["hand_axis"],
    );
    has(err(ok.replace("map = \"project\"", "map = \"project\"\norient = \"sky\"")), &["sky"]);
    has(err(ok.replace("name = \"end\"", "name = \"s\"")), &["unique"]);
    // A platform's speed limit is a speed; a wrist roll an angle.
    let forward =
        |v: &str| one_state(r#"{ kind = "free" }"#, "project", &format!("{{ kind = \"forward\", v_max = {v} }}"), "{ after = 1.0 }");
    TaskSpec::parse(&forward("0.15"), "t.toml").unwrap();
    has(err(forward("0.0")), &["state[0] (s).platform.v_max", "> 0"]);
    has(err(forward("nan")), &["platform.v_max"]);
    TaskSpec::parse(&ok.replace("map = \"project\"", "map = \"project\"\nwrist_roll = -0.4"), "t.toml").unwrap();
    has(err(ok.replace("map = \"project\"", "map = \"project\"\nwrist_roll = inf")), &["state[0] (s).wrist_roll", "finite"]);
}

/// Run `spec` with a hand that reaches its target exactly each tick and a chair that stands
/// (or integrates the machine's drive command as a unicycle); returns the targets.
fn run(spec: TaskSpec, p0: Vector3<f64>, axes: [f64; 3], ticks: u64, chair: &mut Se3) -> (Vec<Vector3<f64>>, TaskRun) {
    let mut run = TaskRun::new(spec, p0);
    let d = door();
    let mut p = p0;
    let mut out = Vec::new();
    for k in 0..ticks {
        let o = run.update(&TaskInput {
            tick: k,
            dt: 1e-3,
            x_fc: chair,
            p_hand: p,
            axes,
            grasp: Grasp::Open,
            presses: 0,
            door: Some(&d),
            f_hand: Vector3::zeros(),
        });
        p = o.target;
        out.push(o.target);
        if let PlatformCmd::Drive([v, w]) = o.platform {
            let th = chair.rot[(1, 0)].atan2(chair.rot[(0, 0)]) + w * 1e-3;
            let t = chair.trans + Vector3::new(th.cos(), th.sin(), 0.0) * v * 1e-3;
            *chair = Se3::new(*nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), th).matrix(), t);
        }
    }
    (out, run)
}

/// One state on the circle about the hinge, opening (1.2 rad at most), the user's forward
/// command along it.
fn opening_arc() -> String {
    one_state(
        r#"{ kind = "arc", center = { frame = "door", at = [0.0, 0.0, 0.0] }, axis = { frame = "door", dir = [0.0, 0.0, 1.0] }, toward = { frame = "door", dir = [0.0, 1.0, 0.0] }, max_angle = 1.2 }"#,
        "forward",
        r#"{ kind = "stop" }"#,
        "{ progress = 5.0 }",
    )
}

#[test]
fn an_arc_keeps_the_hand_on_the_circle_about_the_hinge_and_stops_at_its_end() {
    let text = opening_arc();
    let spec = TaskSpec::parse(&text, "arc").unwrap();
    let p0 = door().grip;
    let hinge = Vector3::new(3.05, -0.3, 0.0);
    let r0 = (p0 - hinge).xy().norm();
    let (targets, arc) = run(spec, p0, [1.0, 0.0, 0.0], 20_000, &mut Se3::identity());
    for t in &targets {
        assert!(((t - hinge).xy().norm() - r0).abs() < 1e-9, "off the circle: {t:?}");
        assert!((t.z - p0.z).abs() < 1e-12);
    }
    // Forward opens (the first step goes into the push direction +x), and it stops at max.
    assert!(targets[10].x > p0.x);
    assert!((arc.progress - 1.2).abs() < 1e-9, "progress {}", arc.progress);
    // 0.1 m/s along a 0.79 m radius: 1.2 rad takes 9.5 s; by 20 s it has stopped at the end.
    let k_end = targets.iter().position(|t| (t - targets[19_999]).norm() < 1e-12).unwrap();
    let expect = 1.2 * r0 / 0.1 / 1e-3;
    assert!((k_end as f64 - expect).abs() < 5.0, "reached the end at tick {k_end}, expected {expect:.0}");
    // A state's own `speed` replaces the task's: at 0.05 m/s the same arc takes twice as long.
    let slow = TaskSpec::parse(&text.replace("map = \"forward\"", "map = \"forward\"\nspeed = 0.05"), "arc").unwrap();
    let (targets, _) = run(slow, p0, [1.0, 0.0, 0.0], 30_000, &mut Se3::identity());
    let k_end = targets.iter().position(|t| (t - targets[29_999]).norm() < 1e-12).unwrap();
    assert!((k_end as f64 - 2.0 * expect).abs() < 10.0, "slow state reached the end at tick {k_end}, expected {:.0}", 2.0 * expect);
}

#[test]
fn a_hand_oriented_by_its_arc_turns_with_it_about_the_arcs_axis() {
    // The hand holding a handle turns with the leaf: the rotations the machine hands out over
    // the arc compose to the arc's angle about the hinge axis, tick by tick as the target moves.
    let text = opening_arc().replace("map = \"forward\"", "map = \"forward\"\norient = \"fixture\"");
    let spec = TaskSpec::parse(&text, "arc").unwrap();
    let d = door();
    let chair = Se3::identity();
    let holding = |tick: u64, p_hand: Vector3<f64>| TaskInput {
        tick,
        dt: 1e-3,
        x_fc: &chair,
        p_hand,
        axes: [1.0, 0.0, 0.0],
        grasp: Grasp::Holding,
        presses: 0,
        door: Some(&d),
        f_hand: Vector3::zeros(),
    };
    let hinge = Vector3::new(3.05, -0.3, 0.0);
    let mut run = TaskRun::new(spec, d.grip);
    let (mut p, mut r) = (d.grip, nalgebra::Rotation3::<f64>::identity());
    for k in 0..20_000 {
        let o = run.update(&holding(k, p));
        let (axis, angle) = o.turn.expect("an arc with orient = fixture turns the hand");
        // D's z: vertical, its sign the door's opening sense.
        assert!((axis.z.abs() - 1.0).abs() < 1e-12 && axis.xy().norm() < 1e-12, "about the hinge's vertical axis: {axis:?}");
        r = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_unchecked(axis), angle) * r;
        p = o.target;
        // The hand's frame stays fixed to the leaf: the hinge-to-hand direction, seen from the
        // hand, does not turn.
        let seen = r.inverse() * (p - hinge).xy().push(0.0).normalize();
        let seen0 = (d.grip - hinge).xy().push(0.0).normalize();
        assert!((seen - seen0).norm() < 1e-9, "tick {k}: the hand turned unlike the leaf");
    }
    assert!((r.angle() - 1.2).abs() < 1e-9, "turned {} rad with the arc's 1.2", r.angle());
    // Without it, no turn; and a state that is not an arc cannot ask for it.
    let plain = TaskSpec::parse(&text.replace("orient = \"fixture\"\n", ""), "arc").unwrap();
    let mut run = TaskRun::new(plain, d.grip);
    assert_eq!(run.update(&holding(0, d.grip)).turn, None);
    let line = one_state(r#"{ kind = "free" }"#, "project", r#"{ kind = "stop" }"#, "{ after = 1.0 }")
        .replace("map = \"project\"", "map = \"project\"\norient = \"fixture\"");
    let e = TaskSpec::parse(&line, "t.toml").unwrap_err().to_string();
    assert!(e.contains("state[0] (s).orient") && e.contains("arc"), "{e}");
}

/// The arc about a hinge estimated 8 cm off (a leaf 8 cm wider than the door model's), run
/// with a hand that holds the handle: it stays on the true circle about the true hinge, the
/// target only pulling it along (the radial projection of the target onto that circle).
/// Returns the largest distance of the target from the true circle after `settle` ticks,
/// the corrections the machine found, and its progress.
fn arc_on_a_wider_door(refine: &str, settle: usize) -> (f64, [Vector3<f64>; 2], f64) {
    let text = one_state(&door_arc("door", refine), "forward", r#"{ kind = "stop" }"#, "{ progress = 5.0 }");
    let (worst, run, _) = hold_the_handle_on_a_wider_door(&text, settle, 16_000);
    (worst, run.door_corrections(), run.progress)
}

/// An arc of 1.2 rad about the vertical axis through `center` (a frame's origin), opening
/// toward the push direction, with `refine` appended.
fn door_arc(center: &str, refine: &str) -> String {
    format!(
        r#"{{ kind = "arc", center = {{ frame = "{center}", at = [0.0, 0.0, 0.0] }}, axis = {{ frame = "door", dir = [0.0, 0.0, 1.0] }}, toward = {{ frame = "door", dir = [0.0, 1.0, 0.0] }}, max_angle = 1.2{refine} }}"#
    )
}

/// Run the task `text` for `ticks` with the hand on the handle of a door whose hinge is 8 cm
/// farther from the grip than the estimate says (the target's radial projection onto the
/// true circle) while it holds it; returns the largest distance of the target from the true
/// circle after `settle` ticks, the run and the hand's last position.
fn hold_the_handle_on_a_wider_door(text: &str, settle: usize, ticks: u64) -> (f64, TaskRun, Vector3<f64>) {
    let mut run = TaskRun::new(TaskSpec::parse(text, "arc").unwrap(), door().grip);
    let d = door();
    let truth = Vector3::new(3.05, -0.38, 0.0);
    let r_true = (d.grip - truth).xy().norm();
    let on_true = |t: &Vector3<f64>| {
        let r = (t - truth).xy();
        let xy = truth.xy() + r * (r_true / r.norm());
        Vector3::new(xy.x, xy.y, t.z)
    };
    let mut p = d.grip;
    let mut worst = 0.0f64;
    for k in 0..ticks {
        let o = run.update(&TaskInput {
            tick: k,
            dt: 1e-3,
            x_fc: &Se3::identity(),
            p_hand: p,
            axes: [1.0, 0.0, 0.0],
            grasp: Grasp::Holding,
            presses: 0,
            door: Some(&d),
            f_hand: Vector3::zeros(),
        });
        if run.state == 0 {
            if k as usize >= settle {
                worst = worst.max(((o.target - truth).xy().norm() - r_true).abs());
            }
            p = on_true(&o.target);
        } else {
            p = o.target; // let go: the hand follows its target
        }
    }
    (worst, run, p)
}

#[test]
fn a_refined_arc_finds_the_hinge_from_the_hands_path_and_keeps_it_for_later_states() {
    // Without refinement the target's circle is not the handle's: 8 cm of radius error
    // grows into a target off the handle's path by several centimetres (the hand's spring
    // pulls on the door across its path).
    let (worst_plain, fix_plain, _) = arc_on_a_wider_door("", 0);
    assert!(worst_plain > 0.03, "the plain arc's target stays within {worst_plain} m of the true circle");
    assert_eq!(fix_plain, [Vector3::zeros(); 2]);
    // Refined along the closed leaf (the hinge is on that line), within 15 cm: once the arc
    // has a sagitta of 1 cm (~9° at 0.8 m) the fit is used and the centre moves to it at
    // 5 cm/s; from then on the target stays on the handle's circle.
    let refine = r#", refine = { along = { frame = "door", dir = [1.0, 0.0, 0.0] }, range = 0.15 }"#;
    let (worst, fix, progress) = arc_on_a_wider_door(refine, 6_000);
    println!("plain arc: {worst_plain:.4} m off; refined: {worst:.5} m off after 6 s, hinge correction {:?}", fix[0]);
    let expect = Vector3::new(0.0, -0.08, 0.0);
    assert!((fix[0] - expect).norm() < 2e-3, "hinge correction {:?}, the truth {expect:?}", fix[0]);
    assert_eq!(fix[1], Vector3::zeros(), "the pivot is not touched");
    assert!(worst < 2e-3, "the refined target is {worst} m off the handle's circle");
    assert!(progress > 1.0, "progress {progress}");
    // A fit beyond the model's tolerance contradicts the model and is not used: with 5 cm
    // allowed, the 8 cm this path says leaves the estimate as it was (and the target off the
    // handle's circle, as the plain arc's).
    let (worst_small, fix_small, _) = arc_on_a_wider_door(&refine.replace("range = 0.15", "range = 0.05"), 0);
    assert_eq!(fix_small[0], Vector3::zeros(), "a correction beyond the range was used: {:?}", fix_small[0]);
    assert!(worst_small > 0.03, "{worst_small}");
    // The path is fitted over the state's first `window` seconds only: a fit frozen before
    // the arc has its 1 cm of sagitta (1.2 s at 0.1 m/s) leaves the estimate as it was.
    let (_, fix_short, _) = arc_on_a_wider_door(&refine.replace("range = 0.15", "range = 0.15, window = 0.5"), 0);
    assert_eq!(fix_short[0], Vector3::zeros(), "a fit from after its window was used: {:?}", fix_short[0]);
    // With 10 cm allowed the 8 cm are inside and found.
    let (_, fix_ten, _) = arc_on_a_wider_door(&refine.replace("range = 0.15", "range = 0.1"), 6_000);
    assert!((fix_ten[0] - expect).norm() < 2e-3, "hinge correction {:?}", fix_ten[0]);
    // The states after it use the corrected hinge: a line to 0.9 m above the hinge ends above
    // the true one (this door's ẑ = x̂ × ŷ points down: 0.9 m up is z = −0.9 in D).
    let two = one_state(&door_arc("door", refine), "forward", r#"{ kind = "stop" }"#, "{ progress = 1.0 }").replace(
        "[[state]]\nname = \"end\"",
        "[[state]]\nname = \"after\"\nfixture = { kind = \"line\", to = { frame = \"door\", at = [0.0, 0.0, -0.9] } }\nmap = \"auto\"\nplatform = { kind = \"stop\" }\nhand = \"open\"\n[[state.transition]]\nto = \"end\"\nwhen = { at_goal = 0.001 }\n[[state.transition]]\nto = \"end\"\nwhen = { after = 100.0 }\n[[state]]\nname = \"end\"",
    )
    .replacen("to = \"end\"\nwhen = { progress = 1.0 }", "to = \"after\"\nwhen = { progress = 1.0 }", 1);
    let (_, after, end) = hold_the_handle_on_a_wider_door(&two, 0, 40_000);
    assert_eq!(after.state_name(), "end", "the line after the arc ends");
    let hinge_true = Vector3::new(3.05, -0.38, 0.9);
    assert!((end - hinge_true).norm() < 3e-3, "the later state's line ended at {end:?}, the true hinge {hinge_true:?}");
    // A refined centre must be the hinge or the pivot, refined across the axis.
    let bad = |r: &str| {
        let text = one_state(&door_arc("floor", r), "forward", r#"{ kind = "stop" }"#, "{ progress = 5.0 }");
        TaskSpec::parse(&text, "t.toml").unwrap_err().to_string()
    };
    assert!(bad(refine).contains("fixture.refine"), "{}", bad(refine));
    let text = one_state(
        &door_arc("door", &refine.replace("dir = [1.0, 0.0, 0.0]", "dir = [0.0, 0.0, 1.0]")),
        "forward",
        r#"{ kind = "stop" }"#,
        "{ progress = 5.0 }",
    );
    let e = TaskSpec::parse(&text, "t.toml").unwrap_err().to_string();
    assert!(e.contains("fixture.refine.along") && e.contains("across the axis"), "{e}");
    let e = TaskSpec::parse(&text.replace("range = 0.15", "range = -1.0"), "t.toml").unwrap_err().to_string();
    assert!(e.contains("fixture.refine.range"), "{e}");
}

#[test]
fn a_line_guides_only_toward_its_goal_and_the_lead_is_bounded() {
    let text = one_state(
        r#"{ kind = "line", to = { frame = "grip", at = [0.0, -0.1, 0.0] } }"#,
        "project",
        r#"{ kind = "stop" }"#,
        "{ at_goal = 0.005 }",
    );
    let spec = TaskSpec::parse(&text, "line").unwrap();
    let p0 = Vector3::new(2.5, -0.2, 0.8);
    let goal = door().grip - Vector3::x() * 0.1;
    let dir = (goal - p0).normalize();
    // A command partly against the line moves nothing; one toward the goal moves along it.
    let (t_back, _) = run(spec.clone(), p0, [-(dir.x), -(dir.y), -(dir.z)], 500, &mut Se3::identity());
    assert!((t_back[499] - p0).norm() < 1e-12, "pushed back past the start: {:?}", t_back[499]);
    let (t, run) = run(spec, p0, [dir.x, dir.y, dir.z], 20_000, &mut Se3::identity());
    for x in &t {
        let off = (x - p0) - dir * (x - p0).dot(&dir);
        assert!(off.norm() < 1e-9, "off the line");
    }
    assert_eq!(run.state_name(), "end", "at_goal fired");
    assert!((t.last().unwrap() - goal).norm() < 0.006);
    // A hand held back (it stays at the start): the target leads it by at most lead_max,
    // the task's or the state's own.
    let held_lead = |text: &str| {
        let mut held = TaskRun::new(TaskSpec::parse(text, "line").unwrap(), p0);
        let d = door();
        let mut lead: f64 = 0.0;
        for k in 0..5000 {
            let o = held.update(&TaskInput {
                tick: k,
                dt: 1e-3,
                x_fc: &Se3::identity(),
                p_hand: p0,
                axes: [dir.x, dir.y, dir.z],
                grasp: Grasp::Open,
                presses: 0,
                door: Some(&d),
                f_hand: Vector3::zeros(),
            });
            lead = lead.max((o.target - p0).norm());
        }
        lead
    };
    let text = one_state(
        r#"{ kind = "line", to = { frame = "grip", at = [0.0, -0.1, 0.0] } }"#,
        "project",
        r#"{ kind = "stop" }"#,
        "{ at_goal = 0.005 }",
    );
    let lead = held_lead(&text);
    assert!((lead - 0.05).abs() < 1e-9, "lead {lead}");
    let own = text.replace("hand = \"open\"", "hand = \"open\"\nlead_max = 0.08");
    assert_ne!(own, text);
    let lead = held_lead(&own);
    assert!((lead - 0.08).abs() < 1e-9, "the state's own lead {lead}");
    for bad in ["0.0", "0.3", "nan"] {
        let e = TaskSpec::parse(&own.replace("lead_max = 0.08", &format!("lead_max = {bad}")), "t.toml").unwrap_err().to_string();
        assert!(e.contains("state[0]") && e.contains("lead_max") && e.contains("(0, 0.2]"), "{e}");
    }
}

#[test]
fn the_approach_drives_a_unicycle_to_its_pose_and_reports_aligned() {
    let text = one_state(
        r#"{ kind = "carry" }"#,
        "project",
        r#"{ kind = "approach", at = { frame = "door", at = [0.575, -0.85, 0.0] } }"#,
        "{ aligned = [0.03, 0.015] }",
    );
    let spec = TaskSpec::parse(&text, "approach").unwrap();
    for start in [[1.2, 0.0, 0.0], [1.0, -0.4, 0.3], [1.4, 0.6, -0.25]] {
        let mut chair =
            Se3::new(*nalgebra::Rotation3::from_axis_angle(&Vector3::z_axis(), start[2]).matrix(), Vector3::new(start[0], start[1], 0.0));
        let (_, run) = run(spec.clone(), Vector3::new(2.0, 0.0, 0.9), [0.0; 3], 30_000, &mut chair);
        let th = chair.rot[(1, 0)].atan2(chair.rot[(0, 0)]);
        println!("from {start:?}: ended at ({:.3}, {:.3}, {:.4}) in state {}", chair.trans.x, chair.trans.y, th, run.state_name());
        assert_eq!(run.state_name(), "end", "aligned from {start:?}");
        assert!((chair.trans.x - 2.2).abs() < 0.03 && (chair.trans.y - 0.275).abs() < 0.03 && th.abs() < 0.015);
    }
}

#[test]
fn an_approach_with_a_heading_ends_facing_it() {
    // Facing back along the wall (−y in F, −x of D): the closing pose of the door task.
    let text = one_state(
        r#"{ kind = "carry" }"#,
        "project",
        r#"{ kind = "approach", at = { frame = "door", at = [0.15, 1.75, 0.0] }, heading = { frame = "door", dir = [-1.0, 0.0, 0.0] } }"#,
        "{ aligned = [0.03, 0.015] }",
    );
    let spec = TaskSpec::parse(&text, "approach").unwrap();
    let mut chair = Se3::new(Matrix3::identity(), Vector3::new(4.25, 0.27, 0.0));
    let (_, run) = run(spec, Vector3::new(4.9, -0.1, 0.95), [0.0; 3], 40_000, &mut chair);
    let th = chair.rot[(1, 0)].atan2(chair.rot[(0, 0)]);
    assert_eq!(run.state_name(), "end");
    // D's origin (3.05, −0.3), D's x = F's y, D's y = F's x: the goal is (4.8, −0.15) in F.
    assert!((chair.trans.x - 4.8).abs() < 0.03 && (chair.trans.y + 0.15).abs() < 0.03, "{:?}", chair.trans);
    assert!((th + std::f64::consts::FRAC_PI_2).abs() < 0.015, "heading {th}");
}

/// A guarded move: the hand driven along a 1 m line stops against something at `wall` m;
/// returns the tick at which the state was left under `when` (none in 6 s).
fn leaves_at(when: &str, wall: f64) -> Option<u64> {
    let text = one_state(r#"{ kind = "line", to = { frame = "floor", at = [3.0, 0.0, 0.9] } }"#, "forward", r#"{ kind = "stop" }"#, when);
    let spec = TaskSpec::parse(&text, "stall").unwrap();
    let mut run = TaskRun::new(spec, Vector3::new(2.0, 0.0, 0.9));
    let chair = Se3::identity();
    let d = door();
    let mut p = Vector3::new(2.0, 0.0, 0.9);
    for k in 0..6000u64 {
        let o = run.update(&TaskInput {
            tick: k,
            dt: 1e-3,
            x_fc: &chair,
            p_hand: p,
            axes: [1.0, 0.0, 0.0],
            grasp: Grasp::Open,
            presses: 0,
            door: Some(&d),
            f_hand: Vector3::zeros(),
        });
        p = o.target;
        p.x = p.x.min(2.0 + wall);
        if run.state_name() == "end" {
            return Some(k);
        }
    }
    None
}

#[test]
fn a_hand_against_something_stalls_its_fixture() {
    // A line of 1 m driven at full command; the hand stops 0.2 m along it (a wall): after
    // 0.5 s without progress the state is left, and not before.
    let k = leaves_at("{ stalled = 0.5 }", 0.2).expect("the stalled hand leaves the state");
    // 0.2 m at 0.1 m/s takes 2 s; stalled 0.5 s after the last 2 mm of progress.
    assert!((2400..2600).contains(&k), "left at tick {k}");
}

#[test]
fn a_guarded_move_ends_on_a_stall_only_past_where_contact_was_expected() {
    // Stopped at 0.2 m, where 0.15 m was the least expected: left 0.5 s after the last 2 mm.
    let k = leaves_at("{ stalled_past = [0.15, 0.5] }", 0.2).expect("a stall past 0.15 m ends the state");
    assert!((2400..2600).contains(&k), "left at tick {k}");
    // Stopped short, at 0.1 m: no end (a plain stall would end it).
    assert_eq!(leaves_at("{ stalled_past = [0.15, 0.5] }", 0.1), None, "a stall short of 0.15 m must not end the state");
    assert!(leaves_at("{ stalled = 0.5 }", 0.1).is_some());
    // Bad values are named.
    let text = one_state(
        r#"{ kind = "line", to = { frame = "floor", at = [3.0, 0.0, 0.9] } }"#,
        "forward",
        r#"{ kind = "stop" }"#,
        "{ stalled_past = [0.1, -1.0] }",
    );
    let e = TaskSpec::parse(&text, "bad").unwrap_err().to_string();
    assert!(e.contains("transition[0]") && e.contains("StalledPast"), "{e}");
}

#[test]
fn the_hand_axis_turns_by_the_smallest_rotation_at_the_rate() {
    // Tool z forward (F's x), asked to point down: a quarter turn about F's y, 0.4 rad/s.
    let r0 = Matrix3::from_columns(&[-Vector3::z(), Vector3::y(), Vector3::x()]);
    let down = -Vector3::z();
    let mut r = r0;
    let mut steps = 0;
    while (r.column(2) - down).norm() > 1e-9 && steps < 10_000 {
        let next = turn_axis_toward(&r, &down, 0.4e-3);
        let step = (next.transpose() * r).trace();
        assert!(((step - 1.0) / 2.0).clamp(-1.0, 1.0).acos() <= 0.4e-3 + 1e-9, "step too large");
        r = next;
        steps += 1;
    }
    // π/2 at 0.4 mrad per tick.
    assert!((3925..=3928).contains(&steps), "{steps} ticks");
    // Orthonormal, and the roll kept: the y axis (about which it turned) is unchanged.
    assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-9);
    assert!((r.column(1) - Vector3::y()).norm() < 1e-9);
    // Opposite axes still turn; a reached axis stays.
    let up = turn_axis_toward(&r, &Vector3::z(), 0.1);
    assert!((up.column(2).dot(&down) - 0.1f64.cos()).abs() < 1e-9);
    assert_eq!(turn_axis_toward(&r, &down, 0.1), r);
}

/// A task file read as the runtime reads it: the file, then the base it extends (the
/// control crate itself reads no files).
fn load(path: impl AsRef<std::path::Path>) -> std::result::Result<TaskSpec, String> {
    let path = path.as_ref();
    let origin = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| format!("{origin}: {e}"))?;
    let resolved = match edan_control::task::extends_of(&text, &origin).map_err(|e| e.to_string())? {
        None => text,
        Some(base) => {
            let bp = path.parent().unwrap().join(&base);
            let bt = std::fs::read_to_string(&bp).map_err(|e| format!("{origin}: extends = {base:?}: {}: {e}", bp.display()))?;
            edan_control::task::resolve_extends(&text, &origin, &bt, &bp.display().to_string()).map_err(|e| e.to_string())?
        }
    };
    TaskSpec::parse(&resolved, &origin).map_err(|e| e.to_string())
}

#[test]
fn a_derived_task_patches_its_base_and_bad_patches_are_named() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/tasks");
    let seq = dir.join("door_sequential.toml");
    let t = load(&seq).unwrap();
    assert_eq!(t.name, "door_sequential");
    let open = &t.state[t.state_index("open").unwrap()];
    assert_eq!(open.platform, PlatformSpec::Stop, "the patch replaced the platform");
    assert_eq!(open.transition.len(), 4);
    let push = &t.state[t.state_index("push").unwrap()];
    assert_eq!((push.platform, push.transition.len()), (PlatformSpec::Stop, 2), "the patch replaced the push's platform and ends");
    assert!(t.state_index("out_of_reach").is_some(), "the added state is there");
    let base = load(dir.join("door.toml")).unwrap();
    assert_eq!(
        base.state[base.state_index("open").unwrap()].platform,
        PlatformSpec::Forward { v_max: Some(0.15) },
        "the base is untouched"
    );
    assert_eq!(t.state.len(), base.state.len() + 1);
    // Errors name the file and what is wrong.
    let tmp = std::env::temp_dir().join(format!("edan_task_{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    std::fs::copy(dir.join("door.toml"), tmp.join("door.toml")).unwrap();
    let bad = |body: &str| {
        let p = tmp.join("derived.toml");
        std::fs::write(&p, format!("extends = \"door.toml\"\nname = \"d\"\n{body}")).unwrap();
        load(&p).unwrap_err()
    };
    let e = bad("[[patch]]\nstate = \"nosuch\"\nhand = \"open\"\n");
    assert!(e.contains("derived.toml") && e.contains("nosuch"), "{e}");
    let e = bad("speed = 3.0\n");
    assert!(e.contains("speed") && e.contains("only name"), "{e}");
    let e = bad("[[patch]]\nstate = \"open\"\nplatform = { kind = \"hover\" }\n");
    assert!(e.contains("hover"), "{e}");
    std::fs::write(tmp.join("x.toml"), "extends = \"missing.toml\"\nname = \"x\"\n").unwrap();
    let e = load(tmp.join("x.toml")).unwrap_err();
    assert!(e.contains("missing.toml"), "{e}");
    std::fs::remove_dir_all(&tmp).ok();
}

/// The user's full forward command, the hand open, no door: at `tick`, the hand at `p_hand`
/// sensing `f_hand`.
fn forward<'a>(tick: u64, x_fc: &'a Se3, p_hand: Vector3<f64>, f_hand: Vector3<f64>) -> TaskInput<'a> {
    TaskInput { tick, dt: 1e-3, x_fc, p_hand, axes: [1.0, 0.0, 0.0], grasp: Grasp::Open, presses: 0, door: None, f_hand }
}

#[test]
fn a_task_that_gives_up_stops_pressing_where_the_hand_is() {
    // The user pushes along a ray while the hand is held back (by a jammed leaf, say): the
    // target leads the hand by up to `lead_max`. After 1 s the state ends the task.
    let ray = r#"{ kind = "ray", dir = { frame = "floor", dir = [1.0, 0.0, 0.0] }, length = 0.5 }"#;
    let ok = one_state(ray, "forward", r#"{ kind = "stop" }"#, "{ after = 1.0 }");
    let failed = ok.replace("end = \"success\"", "end = \"failure\"");
    assert_ne!(ok, failed);
    let hand = Vector3::new(1.0, 0.0, 1.0);
    let end_target = |text: &str| {
        let mut run = TaskRun::new(TaskSpec::parse(text, "t").unwrap(), hand);
        let x = Se3::identity();
        let (mut lead, mut target) = (0.0, hand);
        for k in 0..1500 {
            target = run.update(&forward(k, &x, hand, Vector3::zeros())).target;
            if run.state_name() == "s" {
                lead = (target - hand).norm();
            }
        }
        assert_eq!(run.state_name(), "end");
        (lead, (target - hand).norm())
    };
    // Ending in success, the path goes on from the target (the lead is kept: a state that
    // follows a successful push continues it smoothly)...
    let (lead, kept) = end_target(&ok);
    assert!(lead > 0.04, "the target led the hand by {lead} m");
    assert!((kept - lead).abs() < 1e-9, "{kept} vs {lead}");
    // ...ending in failure, the target is the hand: nothing goes on pushing.
    let (lead, left) = end_target(&failed);
    assert!(lead > 0.04);
    assert!(left < 1e-12, "the failed task still leads the hand by {left} m");
    // A state that starts at the hand (one entered as the hand lets go) drops the lead too.
    let from_hand = ok.replace("name = \"end\"\n", "name = \"end\"\nstart = \"hand\"\n");
    assert_ne!(ok, from_hand);
    let (lead, left) = end_target(&from_hand);
    assert!(lead > 0.04);
    assert!(left < 1e-12, "the state started at the hand still leads it by {left} m");
}

#[test]
fn a_point_with_a_height_is_at_that_height_above_the_floor_whatever_its_frame_says() {
    // A line to a point of the grip frame, and to the same point with `height`: the second ends at that height, its x and y the same.
    let d = door();
    let goal = |height: &str| {
        let line = format!(r#"{{ kind = "line", to = {{ frame = "grip", at = [-0.3, -0.4, 0.3]{height} }} }}"#);
        let mut run = TaskRun::new(
            TaskSpec::parse(&one_state(&line, "auto", r#"{ kind = "stop" }"#, "{ at_goal = 0.001 }"), "t").unwrap(),
            Vector3::new(2.6, 0.0, 1.0),
        );
        let x = Se3::identity();
        let mut p = Vector3::new(2.6, 0.0, 1.0);
        for k in 0..40_000 {
            p = run
                .update(&TaskInput {
                    tick: k,
                    dt: 1e-3,
                    x_fc: &x,
                    p_hand: p,
                    axes: [0.0; 3],
                    grasp: Grasp::Open,
                    presses: 0,
                    door: Some(&d),
                    f_hand: Vector3::zeros(),
                })
                .target;
        }
        assert_eq!(run.state_name(), "end", "{height}: reached");
        p
    };
    let (framed, level) = (goal(""), goal(", height = 0.98"));
    let expected = d.grip + d.door.rot * Vector3::new(-0.3, -0.4, 0.3);
    assert!((framed - expected).norm() < 2e-3, "{framed:?} vs {expected:?}");
    assert!((framed.z - 0.98).abs() > 0.1, "the frame's own height is another");
    assert!((level.z - 0.98).abs() < 2e-3, "{level:?}");
    assert!((level.xy() - framed.xy()).norm() < 2e-3);
    // Refused: a height that is not one.
    for bad in ["nan", "-0.5", "7.0"] {
        let line = format!(r#"{{ kind = "line", to = {{ frame = "grip", at = [0.0, 0.0, 0.0], height = {bad} }} }}"#);
        let e = TaskSpec::parse(&one_state(&line, "auto", r#"{ kind = "stop" }"#, "{ at_goal = 0.01 }"), "t.toml").unwrap_err().to_string();
        assert!(e.contains("fixture.to.height") && e.contains("t.toml"), "{e}");
    }
}

#[test]
fn a_failed_task_yields_to_what_it_senses_up_to_its_back_off() {
    // The hand pushes along a ray into a body at x = 1 (a leaf); the state gives up after
    // 1 s. Then the body comes on toward the hand at 2 cm/s (a closer's leaf leaning on it):
    // the hand yields along the sensed force, at the task's speed while that force is beyond
    // the residual's noise, `back_off` in all, and holds from there on.
    let ray = r#"{ kind = "ray", dir = { frame = "floor", dir = [1.0, 0.0, 0.0] }, length = 0.5 }"#;
    let text = one_state(ray, "forward", r#"{ kind = "stop" }"#, "{ after = 1.0 }").replace("end = \"success\"", "end = \"failure\"");
    let spec = TaskSpec::parse(&text, "t").unwrap();
    let (back_off, speed) = (spec.back_off, spec.speed);
    assert_eq!(back_off, 0.05, "the default");
    let k = 800.0; // N/m, the impedance's stiffness: the contact force is its pull past the body
    let mut run = TaskRun::new(spec, Vector3::new(0.97, 0.0, 1.0));
    let x = Se3::identity();
    let (mut target, mut body): (Vector3<f64>, f64) = (Vector3::new(0.97, 0.0, 1.0), 1.0);
    let (mut failed_at, mut unloads, mut last_x) = (None, 0, f64::NAN);
    for tick in 0..6000u64 {
        if let Some(t0) = failed_at {
            body -= 0.02e-3 * if tick - t0 < 4000 { 1.0 } else { 0.0 };
        }
        // The hand follows its target up to the body; the body pushes back on what passes it.
        let hand = Vector3::new(target.x.min(body), target.y, target.z);
        let push = k * (target.x - body).max(0.0);
        let o = run.update(&forward(tick, &x, hand, Vector3::new(-push, 0.0, 0.0)));
        unloads += o.unload as u32;
        if o.unload {
            failed_at = Some(tick);
            assert!(push > 30.0, "it pressed on the body when it gave up: {push} N");
            assert!((o.target - hand).norm() <= speed * 1e-3 + 1e-12, "the failure starts at the hand (and yields from this tick on)");
        } else if failed_at.is_some() {
            let step = last_x - o.target.x;
            assert!((-1e-12..=speed * 1e-3 + 1e-12).contains(&step), "yields away from the push, at most at the task's speed: {step}");
            assert!(o.target.y.abs() < 1e-12 && (o.target.z - 1.0).abs() < 1e-12, "only along the push");
            if push > 0.0 && push < 5.0 {
                assert!(step.abs() < 1e-12, "no yield to {push} N, the residual's noise");
            }
        }
        last_x = o.target.x;
        target = o.target;
    }
    assert_eq!(unloads, 1, "the orientation is released once");
    let t0 = failed_at.expect("the task failed");
    let start = 1.0; // the hand at the body when it gave up
    assert!((start - target.x - back_off).abs() < 1e-9, "yielded {} m in all, back_off {back_off}", start - target.x);
    assert!((999..=1001).contains(&t0), "gave up at {t0}");
    // The body came on 8 cm and the hand yielded 5: the yield is bounded in length, so a body
    // that keeps coming meets a hand that holds (24 N here), and the operator's stop is next.
}
