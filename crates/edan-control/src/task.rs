//! Shared control as task state machines (paper Sec. II-B and IV-C). A task is data (a TOML
//! file, `assets/tasks/*.toml`): states, each with a virtual fixture on the end-effector
//! (hold, carry, free, a line to a goal, a ray, a circular arc about an axis, a plane), how the
//! user's 3D command is mapped into the fixture's free direction, the whole-body boundary
//! parameters (x_min, r_x, y_min, y_max), what the platform may do and what the hand does; and
//! transitions that fire on conditions (a door estimate, reaching a goal, progress along an
//! arc, the grasp, the head switch, the chair's alignment or its passage through the door).
//!
//! Geometry refers to named frames: the floor F, the door frame D of
//! [`crate::perception::DoorFrames`], the grip and the lever's pivot (D's axes at those
//! points), and the chair C as it was when the state was entered. `update` takes time as an
//! input and does not allocate.

use crate::boundaries::BoundaryConfig;
use crate::perception::{DoorFrames, DoorModel};
use edan_model::{Se3, wrap_angle};
use nalgebra::{Rotation3, Unit, Vector3};
use serde::Deserialize;

/// A frame geometry is given in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FrameRef {
    /// The floor F.
    Floor,
    /// The door frame D (origin on the hinge axis at the floor).
    Door,
    /// D's axes at the grip point.
    Grip,
    /// D's axes at the lever's pivot.
    Pivot,
    /// The chair C when the state was entered.
    Chair,
}

/// A point in a frame.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PointSpec {
    /// Frame.
    pub frame: FrameRef,
    /// Coordinates, m.
    pub at: [f64; 3],
    /// The point's height above the floor (F's z), m, in place of the one `at` gives: a push
    /// on a leaf's face is made at the arm's height, not at whatever height the door's handle
    /// has (the closing's hand at a lever 0.85-0.91 m high put A2 and A4 on their limits).
    #[serde(default)]
    pub height: Option<f64>,
}

/// A direction in a frame.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DirSpec {
    /// Frame.
    pub frame: FrameRef,
    /// Direction (normalized when used).
    pub dir: [f64; 3],
}

/// The virtual fixture on the end-effector position in a state. The hand's orientation is
/// held as it was when the task started.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum FixtureSpec {
    /// The target stays where it is in the room.
    Hold,
    /// The target stays where it is relative to the chair (the chair carries the arm).
    Carry,
    /// The user moves the target freely in 3D (whole-body control).
    Free,
    /// A line from where the state begins to the goal `to`, travelled only between the two.
    Line {
        /// Goal.
        to: PointSpec,
    },
    /// A ray from where the state begins along `dir`, at most `length` long.
    Ray {
        /// Direction.
        dir: DirSpec,
        /// Length, m.
        length: f64,
    },
    /// A circular arc about the axis through `center` along `axis`, through the point where
    /// the state begins; the positive sense is the one whose first tangent points along
    /// `toward`; the angle runs from 0 to `max_angle`.
    Arc {
        /// A point of the axis.
        center: PointSpec,
        /// Axis direction.
        axis: DirSpec,
        /// Which way is forward on the arc.
        toward: DirSpec,
        /// Largest angle, rad.
        max_angle: f64,
        /// Refine the centre from the hand's own path while the hand holds a body turning
        /// about it (a grasped handle about the hinge or the lever's pivot): see
        /// [`RefineSpec`]. Default: the centre stays the estimate.
        #[serde(default)]
        refine: Option<RefineSpec>,
    },
    /// The plane through the point where the state begins with normal `normal`.
    Plane {
        /// Normal.
        normal: DirSpec,
    },
}

/// How an arc's centre is refined from the hand's path. The hand holds a body that turns about
/// an axis through the centre, so every hand position `p` is as far from the axis as the
/// state's first one `g0`: the axis lies on the perpendicular bisector of `g0` and `p`.
/// With the centre known to lie on the line through the estimate along `along` (a hinge on
/// the closed leaf's line, at the model's standoff behind the handle), each tick gives one
/// linear equation for the offset `s` along it, `s·(d·u) = d·(m − c₀)` with `d = p − g0`,
/// `m = (p + g0)/2`; their least-squares solution (running sums, no allocation) is weighted
/// by `(d·u)²`, which grows with the arc's sagitta: a short arc says little about its centre.
/// The fit is used once the sagitta `|d·u|` has reached `min_sagitta` and while it lies
/// within `range` (the door model's tolerance: a fit beyond it says the hand's path is not
/// the handle's circle about a hinge of the model, and the estimate stands), and the centre
/// moves toward it at most at `rate`, from the hand's path over the state's first `window`
/// seconds. What the
/// fit found stays with the frame of `center` for the states after it.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RefineSpec {
    /// The line the centre lies on (the hinge's: the closed leaf's direction).
    pub along: DirSpec,
    /// Largest correction of the estimate, m (the tolerance of the door model).
    pub range: f64,
    /// The sagitta of the hand's path (its distance along `along` from the first point)
    /// from which the fit is used, m.
    #[serde(default = "default_min_sagitta")]
    pub min_sagitta: f64,
    /// Largest speed at which the centre moves to the fit, m/s (the target moves with it).
    #[serde(default = "default_refine_rate")]
    pub rate: f64,
    /// How long after the state began the hand's path is fitted, s: the path is taken in F
    /// through odometry, whose error grows with the time the chair is pushed (a chair turned
    /// on its tyres under a long push is not seen by its wheels); the fit then stands.
    #[serde(default = "default_refine_window")]
    pub window: f64,
}

fn default_refine_window() -> f64 {
    20.0
}

fn default_min_sagitta() -> f64 {
    0.01
}

fn default_refine_rate() -> f64 {
    0.05
}

/// How the user's 3D command drives the fixture's free direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum CommandMap {
    /// The commanded translation (in the room) projected on the free direction.
    #[default]
    Project,
    /// The command's forward axis is the speed along the fixture.
    Forward,
    /// The command's downward axis (−z) is the speed along the fixture.
    Down,
    /// The system moves along the fixture at the task's speed by itself (stowing the hand
    /// before the chair drives).
    Auto,
}

/// What the platform does in a state.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum PlatformSpec {
    /// Stands still.
    Stop,
    /// Both degrees of freedom from the whole-body controller (Eq. (23) through Eq. (9)).
    Free,
    /// Forward and backward from the whole-body controller; the heading from an absolute
    /// orientation controller keeping the chair normal to the door on its passing line.
    Forward {
        /// Largest forward and backward speed, m/s (default: the admittance's `eta_max`). A
        /// chair that follows a hand on a fixture needs no more than the hand's own speed to
        /// keep up with it; a state that begins with the hand beyond its boundary (the grasp
        /// made standing, 0.1 m past `r_x`) would otherwise start the chair at the boundary
        /// spring's full speed (0.35 m/s against the hand's 0.12), into the leaf the hand has
        /// only begun to open.
        #[serde(default)]
        v_max: Option<f64>,
    },
    /// Drives itself to the pose at `at` (rotate, drive, rotate), facing the door's push
    /// direction (the paper's alignment normal to the door, with the lateral placement a
    /// 0.95 m door needs) or `heading`.
    Approach {
        /// Where the chair frame C should end up.
        at: PointSpec,
        /// Which way it should face at the end (default: the door's push direction).
        #[serde(default)]
        heading: Option<DirSpec>,
    },
}

/// What the hand's orientation is held in during a state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum OrientSpec {
    /// Held in the room (the floor frame F), as the task began.
    #[default]
    Floor,
    /// Carried with the chair: a chair turning in place turns the hand with it, so that the
    /// arm keeps its posture relative to the chair.
    Chair,
    /// Turned with the state's arc fixture: the orientation the state began with, turned
    /// about the arc's axis by the arc's angle, as a hand holding a lever or pushing a leaf
    /// turns with the body it moves (a grip lets a handle turn about its own axis only).
    /// Needs an arc fixture.
    Fixture,
}

/// Where a state's fixture starts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StartSpec {
    /// At the last target.
    #[default]
    Target,
    /// At the measured hand.
    Hand,
}

/// What the hand does in a state.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HandSpec {
    /// Open.
    Open,
    /// Close (grasp).
    Close,
    /// As it was.
    Keep,
}

/// The grasp state the machine sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Grasp {
    /// Open.
    Open,
    /// Closed on the handle.
    Holding,
    /// Closed on nothing.
    ClosedEmpty,
}

/// A transition's condition.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Condition {
    /// A door estimate is available.
    Detected,
    /// The head switch was pressed in this state.
    HeadSwitch,
    /// The hand holds the handle.
    Holding,
    /// The hand is open.
    Released,
    /// The hand closed on nothing.
    GraspMissed,
    /// The measured hand is within this distance of the fixture's goal, m.
    AtGoal(f64),
    /// The measured progress along the fixture (arc: rad; line, ray: m) reached this.
    Progress(f64),
    /// The chair is at its approach pose within [position m, heading rad].
    Aligned([f64; 2]),
    /// The chair frame C is this far beyond the door's plane in the push direction, m.
    PastDoor(f64),
    /// This long in the state, s.
    After(f64),
    /// The measured progress along the fixture has not grown (by 2 mm or 2 mrad) for this
    /// long, s: the hand is against something (a door against its frame).
    Stalled(f64),
    /// `[p, s]`: the measured progress reached at least `p` (rad or m) and has then not grown
    /// for `s` seconds: a guarded move ended on contact where it was expected (a lever at
    /// its stop, a palm on the handle), not short of it.
    StalledPast([f64; 2]),
}

/// A transition.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Transition {
    /// The state it leads to.
    pub to: String,
    /// When it fires.
    pub when: Condition,
}

/// How a task ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Done.
    Success,
    /// Given up.
    Failure,
}

/// One state.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StateSpec {
    /// Name.
    pub name: String,
    /// What happens in it (shown to the user).
    #[serde(default)]
    pub description: String,
    /// The fixture.
    pub fixture: FixtureSpec,
    /// Command mapping.
    #[serde(default)]
    pub map: CommandMap,
    /// Platform.
    pub platform: PlatformSpec,
    /// Hand.
    pub hand: HandSpec,
    /// What the hand's orientation is held in.
    #[serde(default)]
    pub orient: OrientSpec,
    /// The hand's approach axis (the tool's z) is turned toward this direction, at most at
    /// the task's `turn_rate` (the smallest rotation: the hand's roll about it is kept).
    pub hand_axis: Option<DirSpec>,
    /// Boundaries [x_min, r_x, y_min, y_max] in this state, m (default: the configuration's).
    pub boundaries: Option<[f64; 4]>,
    /// Largest speed along the fixture in this state, m/s (default: the task's `speed`): a
    /// fixture that ends at a hard stop whose place is only estimated is driven slowly.
    pub speed: Option<f64>,
    /// Largest lead of the target over the measured hand along the fixture in this state, m
    /// (default: the task's `lead_max`). The lead times the hand's stiffness along the path is
    /// the most the hand pushes with: a state that opens a door against its closer needs
    /// more than one that only guides the hand.
    pub lead_max: Option<f64>,
    /// Where the state's fixture starts (default: `target`, the last target, so that the
    /// hand's path is continuous). `hand`: at the measured hand, the lead dropped: a state
    /// entered as the hand lets go of what it was pushing must not leave the opened hand a
    /// target ahead of it (the hand lunged 5 cm at 0.3 m/s into the leaf's face: 78 N).
    #[serde(default)]
    pub start: StartSpec,
    /// Largest hand force this state expects to exert on the world, N (default: the
    /// configuration's `contact.force`): a state that pushes a lever or a leaf says how hard
    /// it may push; a contact beyond it stops the robot and fails the task.
    pub contact_force: Option<f64>,
    /// The arm's posture in this state, rad, one per arm joint (A0 … A7): the null-space
    /// joint task of the impedance (`control.impedance.k_posture`) draws the arm toward it
    /// without moving the hand, so the state's reach, push or passage is done in the arm
    /// shape the task was designed for and not in whatever shape the path left it in
    /// (default: none, the elbow task alone).
    pub posture: Option<Vec<f64>>,
    /// The hand's roll about its approach axis, as the angle of the arm's last joint, rad
    /// (this arm's last axis is the tool's z): the hand turns about that axis, at most at the
    /// task's `turn_rate`, until the last joint is there (default: the roll is kept as it
    /// is). A roll accumulated through the states before a turn of the hand can leave the
    /// last joint at its limit when the turn comes; the wrist then cannot follow the target's
    /// roll, the orientation error builds up, and at the wrist's singularity (A6 through 0,
    /// where A5 and A7 line up) A5 takes it all at once.
    pub wrist_roll: Option<f64>,
    /// On entry the door is looked at again: the camera's next detection from here
    /// replaces the task's estimate (a nearer look, and the odometry's error since the first
    /// one left behind), and `detected` fires once it has arrived (default: false).
    #[serde(default)]
    pub look: bool,
    /// The task ends here.
    pub end: Option<Outcome>,
    /// Transitions, checked in order.
    #[serde(default)]
    pub transition: Vec<Transition>,
}

/// Gains of the platform's own controllers in a task.
#[derive(Clone, Copy, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriveConfig {
    /// Largest forward speed when the chair drives itself, m/s.
    pub v_max: f64,
    /// Largest yaw rate, rad/s.
    pub w_max: f64,
    /// Position gain, 1/s.
    pub k_position: f64,
    /// Heading gain, 1/s.
    pub k_heading: f64,
    /// Lateral gain of the passing line, rad/m.
    pub k_lateral: f64,
    /// Heading error below which the chair starts driving toward its goal, rad.
    pub turn_tolerance: f64,
    /// Position error below which the chair turns to its final heading, m.
    pub position_tolerance: f64,
}

/// A task: states and transitions, read from a file and checked.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskSpec {
    /// Name (the CLI's `edan task <name>`).
    pub name: String,
    /// What it does.
    #[serde(default)]
    pub description: String,
    /// The first state.
    pub initial: String,
    /// Largest speed along a fixture, m/s (the user's full command).
    pub speed: f64,
    /// Largest lead of the target over the measured hand along a fixture, m.
    pub lead_max: f64,
    /// Largest rate at which a state's `hand_axis` turns the hand, rad/s.
    #[serde(default = "default_turn_rate")]
    pub turn_rate: f64,
    /// How far the hand may yield once the task has failed, m: a failure starts the hand's
    /// target at the measured hand, and from then on the target moves along the external
    /// force the arm senses on the hand (at `speed`, while that force is beyond the
    /// residual's noise), up to this far in all, so that what the hand was pressing on (a
    /// jammed leaf, a lever sprung back onto it, a closer's leaf) is let go of. 0: the hand
    /// holds where it was.
    #[serde(default = "default_back_off")]
    pub back_off: f64,
    /// What is known of the door.
    pub door: DoorModel,
    /// The platform's own controllers.
    pub drive: DriveConfig,
    /// States.
    pub state: Vec<StateSpec>,
}

fn default_turn_rate() -> f64 {
    0.4
}

fn default_back_off() -> f64 {
    0.05
}

/// A sensed hand force smaller than this, N, is not yielded to (the residual's share of the
/// model's errors and friction: the contact check's floors are 1.5-5 N·m on joints about
/// 0.5-1 m from the hand).
pub const YIELD_FORCE: f64 = 5.0;

/// The base file a task text derives from (`extends = "door.toml"`, relative to the
/// task file), if it names one. `origin` names the text in errors.
pub fn extends_of(text: &str, origin: &str) -> crate::Result<Option<String>> {
    let v: toml::Table = toml::from_str(text).map_err(|e| crate::Error::task(origin, e.to_string()))?;
    match v.get("extends") {
        None => Ok(None),
        Some(b) => Ok(Some(b.as_str().ok_or_else(|| crate::Error::task(origin, "extends: expected a file name"))?.to_string())),
    }
}

/// A task text that derives from another, resolved against the base's text: its own
/// `name` and `description`, and `[[patch]]` tables that replace keys of the base's states
/// (`state = "open"` names the state; every other key replaces that state's key), and
/// `[[state]]` tables appended to the base's states. Returns the resolved TOML text (what a
/// recording carries), or the text itself without `extends`. The caller reads the files
/// (see [`extends_of`]); `origin` and `base_origin` name them in errors.
pub fn resolve_extends(text: &str, origin: &str, base_text: &str, base_origin: &str) -> crate::Result<String> {
    let p = origin;
    let err = |what: String| crate::Error::task(p, what);
    let mut v: toml::Table = toml::from_str(text).map_err(|e| err(e.to_string()))?;
    let Some(base) = v.remove("extends") else {
        return Ok(text.to_string());
    };
    let base = base.as_str().ok_or_else(|| err("extends: expected a file name".into()))?.to_string();
    let mut b: toml::Table = toml::from_str(base_text).map_err(|e| crate::Error::task(base_origin, e.to_string()))?;
    if b.contains_key("extends") {
        return Err(err(format!("extends = {base:?}: the base extends another file (one level only)")));
    }
    let patches = v.remove("patch");
    let added = v.remove("state");
    for (k, val) in v {
        if k != "name" && k != "description" {
            return Err(err(format!("{k}: a derived task sets only name, description and [[patch]]")));
        }
        b.insert(k, val);
    }
    let no_states = || crate::Error::task(base_origin, "no [[state]] tables");
    if let Some(patches) = patches {
        let patches = patches.as_array().ok_or_else(|| err("patch: expected [[patch]] tables".into()))?.clone();
        let states = b.get_mut("state").and_then(|s| s.as_array_mut()).ok_or_else(no_states)?;
        for (i, pt) in patches.iter().enumerate() {
            let pt = pt.as_table().ok_or_else(|| err(format!("patch[{i}]: expected a table")))?;
            let name = pt.get("state").and_then(|s| s.as_str()).ok_or_else(|| err(format!("patch[{i}].state: expected a state name")))?;
            let st = states
                .iter_mut()
                .filter_map(|s| s.as_table_mut())
                .find(|s| s.get("name").and_then(|n| n.as_str()) == Some(name))
                .ok_or_else(|| err(format!("patch[{i}].state = {name:?}: the base has no such state")))?;
            for (k, val) in pt {
                if k != "state" {
                    st.insert(k.clone(), val.clone());
                }
            }
        }
    }
    if let Some(added) = added {
        let added = added.as_array().ok_or_else(|| err("state: expected [[state]] tables".into()))?.clone();
        b.get_mut("state").and_then(|s| s.as_array_mut()).ok_or_else(no_states)?.extend(added);
    }
    toml::to_string(&b).map_err(|e| err(e.to_string()))
}

impl TaskSpec {
    /// Parse and check task text (`origin` names it in errors, with the key).
    pub fn parse(text: &str, origin: &str) -> crate::Result<TaskSpec> {
        let t = Self::parse_recorded(text, origin)?;
        t.check_ends().map_err(|e| e.in_origin(origin))?;
        Ok(t)
    }

    /// [`Self::parse`] for a task recorded with a run: everything is checked but the rule that
    /// every state ends ([`Self::check_ends`]), which is newer than some recordings; such a
    /// task replays as it ran.
    pub fn parse_recorded(text: &str, origin: &str) -> crate::Result<TaskSpec> {
        let t: TaskSpec = toml::from_str(text).map_err(|e| crate::Error::task(origin, e.to_string()))?;
        t.validate().map_err(|e| e.in_origin(origin))?;
        Ok(t)
    }

    /// A task that cannot finish must still end: every state that is not an end leaves after
    /// a time (`after`) or when its progress stalls (`stalled`).
    pub fn check_ends(&self) -> crate::Result<()> {
        for (i, s) in self.state.iter().enumerate() {
            if s.end.is_none() && !s.transition.iter().any(|t| matches!(t.when, Condition::After(_) | Condition::Stalled(_))) {
                return Err(format!(
                    "state[{i}] ({}).transition: a state that is not an end needs a timeout (`when = {{ after = s }}`) or a progress condition (`when = {{ stalled = s }}`), so that a task that cannot finish ends",
                    s.name
                )
                .into());
            }
        }
        Ok(())
    }

    /// Index of the state called `name`.
    pub fn state_index(&self, name: &str) -> Option<usize> {
        self.state.iter().position(|s| s.name == name)
    }

    /// Check names, references, numbers and that every state is reachable.
    pub fn validate(&self) -> crate::Result<()> {
        let pos =
            |key: String, v: f64| if v.is_finite() && v > 0.0 { Ok(()) } else { Err(format!("{key} = {v}: expected a finite number > 0")) };
        pos("speed".into(), self.speed)?;
        pos("lead_max".into(), self.lead_max)?;
        pos("turn_rate".into(), self.turn_rate)?;
        if !(self.back_off.is_finite() && (0.0..=0.2).contains(&self.back_off)) {
            return Err(format!("back_off = {}: expected a finite number in [0, 0.2] m", self.back_off).into());
        }
        let d = &self.drive;
        for (k, v) in [
            ("v_max", d.v_max),
            ("w_max", d.w_max),
            ("k_position", d.k_position),
            ("k_heading", d.k_heading),
            ("turn_tolerance", d.turn_tolerance),
            ("position_tolerance", d.position_tolerance),
        ] {
            pos(format!("drive.{k}"), v)?;
        }
        if !(d.k_lateral.is_finite() && d.k_lateral >= 0.0) {
            return Err(format!("drive.k_lateral = {}: expected a finite number ≥ 0", d.k_lateral).into());
        }
        let m = &self.door;
        for (k, v) in [("grip_from_hinge", m.grip_from_hinge), ("grip_standoff", m.grip_standoff), ("grip_fraction", m.grip_fraction)] {
            pos(format!("door.{k}"), v)?;
        }
        if !(m.lever_radius.is_finite() && m.lever_radius >= 0.0) || m.grip_fraction > 1.0 {
            return Err("door.lever_radius must be ≥ 0 and door.grip_fraction in (0, 1]".into());
        }
        if self.state.is_empty() {
            return Err("state: a task needs at least one state".into());
        }
        for (i, s) in self.state.iter().enumerate() {
            let key = |k: &str| format!("state[{i}] ({}).{k}", s.name);
            if s.name.is_empty() || self.state.iter().filter(|o| o.name == s.name).count() > 1 {
                return Err(format!("{}: state names must be non-empty and unique", key("name")).into());
            }
            let finite3 = |k: &str, v: [f64; 3]| {
                if v.iter().all(|x| x.is_finite()) { Ok(()) } else { Err(format!("{} = {v:?}: expected finite numbers", key(k))) }
            };
            let point = |k: &str, p: &PointSpec| {
                finite3(&format!("{k}.at"), p.at)?;
                match p.height {
                    Some(h) if !(h.is_finite() && (0.0..=3.0).contains(&h)) => {
                        Err(format!("{} = {h}: expected a height above the floor in [0, 3] m", key(&format!("{k}.height"))))
                    }
                    _ => Ok(()),
                }
            };
            let dir = |k: &str, v: &DirSpec| {
                finite3(k, v.dir)?;
                if Vector3::from(v.dir).norm() < 1e-9 {
                    Err(format!("{} = {:?}: expected a non-zero direction", key(k), v.dir))
                } else {
                    Ok(())
                }
            };
            match &s.fixture {
                FixtureSpec::Hold | FixtureSpec::Carry | FixtureSpec::Free => {}
                FixtureSpec::Line { to } => point("fixture.to", to)?,
                FixtureSpec::Ray { dir: d, length } => {
                    dir("fixture.dir", d)?;
                    pos(key("fixture.length"), *length)?;
                }
                FixtureSpec::Arc { center, axis, toward, max_angle, refine } => {
                    point("fixture.center", center)?;
                    dir("fixture.axis", axis)?;
                    dir("fixture.toward", toward)?;
                    pos(key("fixture.max_angle"), *max_angle)?;
                    if let Some(r) = refine {
                        dir("fixture.refine.along", &r.along)?;
                        pos(key("fixture.refine.range"), r.range)?;
                        pos(key("fixture.refine.min_sagitta"), r.min_sagitta)?;
                        pos(key("fixture.refine.rate"), r.rate)?;
                        pos(key("fixture.refine.window"), r.window)?;
                        if !matches!(center.frame, FrameRef::Door | FrameRef::Pivot) {
                            return Err(format!(
                                "{}: a refined centre is the door's hinge or the lever's pivot (frame \"door\" or \"pivot\")",
                                key("fixture.refine")
                            )
                            .into());
                        }
                        let (u, a) = (Vector3::from(r.along.dir), Vector3::from(axis.dir));
                        if r.along.frame != axis.frame || u.normalize().dot(&a.normalize()).abs() > 0.1 {
                            return Err(format!(
                                "{}: the line the centre is refined along must be across the axis, given in the axis's frame",
                                key("fixture.refine.along")
                            )
                            .into());
                        }
                    }
                }
                FixtureSpec::Plane { normal } => dir("fixture.normal", normal)?,
            }
            if let PlatformSpec::Forward { v_max: Some(v) } = s.platform {
                pos(key("platform.v_max"), v)?;
            }
            if let PlatformSpec::Approach { at, heading } = &s.platform {
                point("platform.at", at)?;
                if let Some(h) = heading {
                    dir("platform.heading", h)?;
                    // Every frame's z is vertical (D's and the grip's too): a heading needs x or y.
                    if h.dir[0].hypot(h.dir[1]) < 1e-9 {
                        return Err(format!("{} = {:?}: expected a horizontal direction", key("platform.heading.dir"), h.dir).into());
                    }
                }
            }
            if let Some(h) = &s.hand_axis {
                dir("hand_axis", h)?;
            }
            if s.orient == OrientSpec::Fixture && !matches!(s.fixture, FixtureSpec::Arc { .. }) {
                return Err(format!("{} = \"fixture\": the hand turns with an arc fixture; this state's is not one", key("orient")).into());
            }
            if let Some(b) = s.boundaries {
                let [x_min, r_x, y_min, y_max] = b;
                if !(b.iter().all(|x| x.is_finite()) && r_x > 0.0 && x_min < r_x && y_min < y_max) {
                    return Err(format!(
                        "{} = {b:?}: expected [x_min, r_x, y_min, y_max] with r_x > 0, x_min < r_x, y_min < y_max",
                        key("boundaries")
                    )
                    .into());
                }
            }
            if let Some(v) = s.speed.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(format!("{} = {v}: expected a finite number > 0", key("speed")).into());
            }
            if let Some(v) = s.lead_max.filter(|v| !(v.is_finite() && *v > 0.0 && *v <= 0.2)) {
                return Err(format!("{} = {v}: expected a finite number in (0, 0.2] m", key("lead_max")).into());
            }
            if let Some(p) = s.posture.as_ref().filter(|p| !p.iter().all(|x| x.is_finite())) {
                return Err(format!("{} = {p:?}: expected finite joint angles (rad)", key("posture")).into());
            }
            if let Some(v) = s.wrist_roll.filter(|v| !v.is_finite()) {
                return Err(format!("{} = {v}: expected a finite joint angle (rad)", key("wrist_roll")).into());
            }
            if let Some(v) = s.contact_force.filter(|v| !(v.is_finite() && *v > 0.0)) {
                return Err(format!("{} = {v}: expected a finite number > 0 (N)", key("contact_force")).into());
            }
            if s.end.is_some() && !s.transition.is_empty() {
                return Err(format!("{}: an end state has no transitions", key("transition")).into());
            }
            if s.end.is_none() && s.transition.is_empty() {
                return Err(format!("{}: a state that is not an end needs a transition (or `end = \"success\"`)", key("transition")).into());
            }
            for (j, t) in s.transition.iter().enumerate() {
                if self.state_index(&t.to).is_none() {
                    return Err(format!("{}.to = {:?}: no such state", key(&format!("transition[{j}]")), t.to).into());
                }
                let bad = match t.when {
                    Condition::AtGoal(v) | Condition::PastDoor(v) | Condition::After(v) | Condition::Stalled(v) => {
                        !(v.is_finite() && v >= 0.0)
                    }
                    Condition::Progress(v) => !v.is_finite(),
                    Condition::StalledPast([p, t]) => !(p.is_finite() && t.is_finite() && t >= 0.0),
                    Condition::Aligned([p, h]) => !(p.is_finite() && p > 0.0 && h.is_finite() && h > 0.0),
                    _ => false,
                };
                if bad {
                    return Err(
                        format!("{}.when = {:?}: expected finite, non-negative values", key(&format!("transition[{j}]")), t.when).into()
                    );
                }
                if matches!(t.when, Condition::AtGoal(_)) && !matches!(s.fixture, FixtureSpec::Line { .. } | FixtureSpec::Hold) {
                    return Err(format!("{}.when: at_goal needs a line or hold fixture", key(&format!("transition[{j}]"))).into());
                }
                if matches!(t.when, Condition::Stalled(_) | Condition::StalledPast(_) | Condition::Progress(_))
                    && !matches!(s.fixture, FixtureSpec::Line { .. } | FixtureSpec::Ray { .. } | FixtureSpec::Arc { .. })
                {
                    return Err(
                        format!("{}.when: progress and stalled need a line, ray or arc fixture", key(&format!("transition[{j}]"))).into()
                    );
                }
                if matches!(t.when, Condition::Aligned(_)) && !matches!(s.platform, PlatformSpec::Approach { .. }) {
                    return Err(format!("{}.when: aligned needs an approach platform", key(&format!("transition[{j}]"))).into());
                }
            }
        }
        let start = self.state_index(&self.initial).ok_or_else(|| format!("initial = {:?}: no such state", self.initial))?;
        let mut seen = vec![false; self.state.len()];
        let mut todo = vec![start];
        while let Some(i) = todo.pop() {
            if std::mem::replace(&mut seen[i], true) {
                continue;
            }
            todo.extend(self.state[i].transition.iter().filter_map(|t| self.state_index(&t.to)));
        }
        if let Some(i) = seen.iter().position(|s| !s) {
            return Err(format!("state[{i}] ({}): unreachable from the initial state", self.state[i].name).into());
        }
        Ok(())
    }
}

/// What the machine sees each tick (all in the floor frame F).
#[derive(Clone, Copy, Debug)]
pub struct TaskInput<'a> {
    /// Tick.
    pub tick: u64,
    /// Period, s.
    pub dt: f64,
    /// The chair's pose (odometry).
    pub x_fc: &'a Se3,
    /// The measured hand position.
    pub p_hand: Vector3<f64>,
    /// The user's command, normalized, in C's axes (x forward, z up).
    pub axes: [f64; 3],
    /// The grasp.
    pub grasp: Grasp,
    /// Head-switch presses so far.
    pub presses: u32,
    /// The door estimate.
    pub door: Option<&'a DoorFrames>,
    /// The external force on the hand as the arm senses it (the momentum observer's residual
    /// fitted to a hand wrench), F, N; zero when the residual is within its floors.
    pub f_hand: Vector3<f64>,
}

/// What the platform is asked to do.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PlatformCmd {
    /// Stand still.
    Stop,
    /// Whole-body control on both degrees of freedom.
    Wbc,
    /// Whole-body control forward, this yaw rate from the orientation controller, rad/s, the
    /// forward speed at most this, m/s (infinite: the admittance's own limit).
    Forward(f64, f64),
    /// Drive at this (forward m/s, yaw rad/s).
    Drive([f64; 2]),
}

/// The machine's output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaskOutput {
    /// The end-effector's position target in F.
    pub target: Vector3<f64>,
    /// The hand.
    pub hand: HandSpec,
    /// The platform.
    pub platform: PlatformCmd,
    /// Boundaries in this state (None: the configuration's).
    pub boundaries: Option<[f64; 4]>,
    /// What the hand's orientation is held in.
    pub orient: OrientSpec,
    /// The direction (F) the hand's approach axis is turned toward, and the largest rate,
    /// rad/s.
    pub hand_axis: Option<(Vector3<f64>, f64)>,
    /// With `orient = fixture`: the rotation of this tick, the unit axis (F) and the angle,
    /// rad, by which the arc's target turned (the hand's orientation turns with it).
    pub turn: Option<(Vector3<f64>, f64)>,
    /// The task ended in failure this tick: the hand's orientation target is to be the
    /// measured orientation (as the position target starts at the measured hand), so that no
    /// lead of the orientation goes on pressing what stopped the task.
    pub unload: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Fixture {
    Hold(Vector3<f64>),
    Carry(Vector3<f64>),
    Free,
    Line { p0: Vector3<f64>, d: Vector3<f64>, len: f64, s: f64 },
    Arc { c: Vector3<f64>, a: Unit<Vector3<f64>>, r0: Vector3<f64>, theta: f64, max: f64, fit: Option<CentreFit> },
    Plane { n: Vector3<f64> },
}

/// The running fit of a refined arc's centre (see [`RefineSpec`]).
#[derive(Clone, Copy, Debug, PartialEq)]
struct CentreFit {
    spec: RefineSpec,
    /// The estimate the fit corrects, and the unit line it corrects along (F, across the axis).
    c0: Vector3<f64>,
    u: Vector3<f64>,
    /// The hand where the state began, m.
    g0: Vector3<f64>,
    /// Σ (d·u)², Σ (d·u)(d·(m − c₀)), the largest |d·u| seen.
    saa: f64,
    sab: f64,
    sagitta: f64,
    /// Which frame's offset it refines: 0 the door (hinge), 1 the pivot; and that frame's
    /// offset when the fit began (`c0` includes it).
    frame: usize,
    shift0: Vector3<f64>,
    /// The correction found so far (moved toward the fit at `rate`), F, m.
    shift: Vector3<f64>,
}

impl CentreFit {
    /// Add the hand position `p` and return the offset along `u` once it is usable: the fit,
    /// or 0 (the estimate) while the fit lies beyond `range`, where the path contradicts the
    /// door model (a hand whose path is not the handle's circle: a jammed leaf pushed hard,
    /// the chair turned under the push unseen by its wheels).
    fn add(&mut self, p: &Vector3<f64>, a: &Vector3<f64>) -> Option<f64> {
        let d = p - self.g0;
        let d = d - a * a.dot(&d);
        let m = (p + self.g0) * 0.5 - self.c0;
        let m = m - a * a.dot(&m);
        let (au, b) = (d.dot(&self.u), d.dot(&m));
        if au.is_finite() && b.is_finite() {
            self.saa += au * au;
            self.sab += au * b;
            self.sagitta = self.sagitta.max(au.abs());
        }
        (self.sagitta >= self.spec.min_sagitta && self.saa > 0.0).then(|| {
            let s = self.sab / self.saa;
            if s.abs() <= self.spec.range { s } else { 0.0 }
        })
    }
}

/// A running task.
#[derive(Clone, Debug)]
pub struct TaskRun {
    /// The task.
    pub spec: TaskSpec,
    /// The current state.
    pub state: usize,
    /// The outcome once an end state is reached.
    pub outcome: Option<Outcome>,
    /// Progress along the current fixture (arc: rad, line and ray: m).
    pub progress: f64,
    /// Tick at which the current state was entered.
    pub entered_tick: u64,
    /// Why the task failed to enter a state, if it did.
    pub error: Option<&'static str>,
    fixture: Fixture,
    target: Vector3<f64>,
    entry_chair: Se3,
    presses_at_entry: u32,
    /// Approach: the goal pose (x, y, heading) and the phase (0 turn, 1 drive, 2 final turn).
    goal: Option<([f64; 3], u8)>,
    /// The passing line: a point and its heading.
    line: Option<([f64; 2], f64)>,
    /// The largest progress in this state and the tick it was reached (for `stalled`).
    best: (f64, u64),
    started: bool,
    /// Ended by [`TaskRun::abort`]: the hand is open and free of the state's orientation.
    aborted: bool,
    /// What refined arcs found of the door's hinge (0) and the lever's pivot (1), F, m:
    /// added to the estimate's points in those frames from then on.
    frame_shift: [Vector3<f64>; 2],
    /// A `look` state waits for a fresh detection (false once it has arrived).
    looking: bool,
    /// A failure end was entered and the next output has not said so yet.
    unload: bool,
    /// Once failed: how far the hand may still yield, m, and how far it has, F.
    yield_left: f64,
    yielded: Vector3<f64>,
}

/// Growth of the progress that counts as moving on (m along lines, rad along arcs).
const STALL_STEP: f64 = 0.002;

fn heading(x: &Se3) -> f64 {
    x.rot[(1, 0)].atan2(x.rot[(0, 0)])
}

impl TaskRun {
    /// Start `spec` with the current end-effector target `target` (F).
    pub fn new(spec: TaskSpec, target: Vector3<f64>) -> TaskRun {
        let state = spec.state_index(&spec.initial).unwrap_or(0);
        TaskRun {
            spec,
            state,
            outcome: None,
            progress: 0.0,
            entered_tick: 0,
            error: None,
            fixture: Fixture::Hold(target),
            target,
            entry_chair: Se3::identity(),
            presses_at_entry: 0,
            goal: None,
            line: None,
            best: (0.0, 0),
            started: false,
            aborted: false,
            frame_shift: [Vector3::zeros(); 2],
            looking: false,
            unload: false,
            yield_left: 0.0,
            yielded: Vector3::zeros(),
        }
    }

    /// Start again from the initial state (no allocation).
    pub fn restart(&mut self) {
        self.state = self.spec.state_index(&self.spec.initial).unwrap_or(0);
        self.outcome = None;
        self.progress = 0.0;
        self.error = None;
        self.goal = None;
        self.line = None;
        self.started = false;
        self.aborted = false;
        self.frame_shift = [Vector3::zeros(); 2];
        self.looking = false;
        self.unload = false;
        self.yield_left = 0.0;
        self.yielded = Vector3::zeros();
    }

    /// Whether the running task waits for a fresh look at the door (a `look` state).
    pub fn wants_look(&self) -> bool {
        self.looking && self.outcome.is_none()
    }

    /// A detection has replaced the door estimate: a `look` state's wait is over.
    pub fn door_arrived(&mut self) {
        self.looking = false;
    }

    /// What refined arcs have found so far of the door estimate's hinge and lever pivot: the
    /// corrections, in F, m, added to the estimate's points in those frames.
    pub fn door_corrections(&self) -> [Vector3<f64>; 2] {
        self.frame_shift
    }

    /// End the task now as a failure, for `reason`, its hand held at `at` (F) and open and
    /// the chair stopped from the next update on (an unexpected contact stopped the robot).
    pub fn abort(&mut self, reason: &'static str, at: Vector3<f64>) {
        self.outcome = Some(Outcome::Failure);
        self.error = Some(reason);
        self.fixture = Fixture::Hold(at);
        self.target = at;
        self.aborted = true;
        self.yield_left = 0.0; // the stop's own retreat has backed the hand off
        self.yielded = Vector3::zeros();
    }

    /// The hand force the current state expects to exert on the world, if it says.
    pub fn contact_force(&self) -> Option<f64> {
        self.spec.state[self.state].contact_force
    }

    /// The current state's arm posture (none once the task has ended).
    pub fn posture(&self) -> Option<&[f64]> {
        if self.outcome.is_some() {
            return None;
        }
        self.spec.state[self.state].posture.as_deref()
    }

    /// The current state's wrist roll (the last joint's angle, rad) and the largest rate at
    /// which the hand turns to it, rad/s (none once the task has ended).
    pub fn wrist_roll(&self) -> Option<(f64, f64)> {
        if self.outcome.is_some() {
            return None;
        }
        self.spec.state[self.state].wrist_roll.map(|q| (q, self.spec.turn_rate))
    }

    /// The current state's name.
    pub fn state_name(&self) -> &str {
        &self.spec.state[self.state].name
    }

    fn point(&self, p: &PointSpec, door: Option<&DoorFrames>) -> Option<Vector3<f64>> {
        let v = Vector3::from(p.at);
        let mut x = match p.frame {
            FrameRef::Floor => v,
            FrameRef::Chair => self.entry_chair.act_point(&v),
            FrameRef::Door => door?.door.act_point(&v) + self.frame_shift[0],
            FrameRef::Grip => door?.grip + door?.door.rot * v,
            FrameRef::Pivot => door?.pivot + door?.door.rot * v + self.frame_shift[1],
        };
        if let Some(h) = p.height {
            x.z = h;
        }
        Some(x)
    }

    fn dir(&self, d: &DirSpec, door: Option<&DoorFrames>) -> Option<Vector3<f64>> {
        let v = Vector3::from(d.dir).normalize();
        Some(match d.frame {
            FrameRef::Floor => v,
            FrameRef::Chair => self.entry_chair.rot * v,
            FrameRef::Door | FrameRef::Grip | FrameRef::Pivot => door?.door.rot * v,
        })
    }

    /// Where a failure starts the hand's target, and the yield it allows from there: the
    /// measured hand (the last target if the hand is not measured).
    fn fail_from(&mut self, inp: &TaskInput) -> Vector3<f64> {
        self.unload = true;
        self.yield_left = self.spec.back_off;
        self.yielded = Vector3::zeros();
        if inp.p_hand.iter().all(|x| x.is_finite()) { inp.p_hand } else { self.target }
    }

    fn enter(&mut self, i: usize, inp: &TaskInput) {
        self.state = i;
        self.entered_tick = inp.tick;
        self.entry_chair = *inp.x_fc;
        self.presses_at_entry = inp.presses;
        self.progress = 0.0;
        self.best = (0.0, inp.tick);
        self.looking = self.spec.state[i].look;
        let (fixture, platform, end) = {
            let s = &self.spec.state[i];
            (s.fixture, s.platform, s.end)
        };
        self.outcome = end;
        // A state continues from the last target, so that the hand's path is continuous; a
        // state that ends the task in failure starts from where the hand is instead, and then
        // yields to what it senses: the target may lead the hand into what stopped it (a
        // jammed leaf, a lever at its stop), and holding that lead, or even the hand's place
        // on it under the model's errors, would go on pressing after the task has given up.
        let from_hand = self.spec.state[i].start == StartSpec::Hand && inp.p_hand.iter().all(|x| x.is_finite());
        let p0 = if end == Some(Outcome::Failure) {
            self.fail_from(inp)
        } else if from_hand {
            inp.p_hand
        } else {
            self.target
        };
        let door = inp.door;
        let built = (|| {
            Some(match fixture {
                FixtureSpec::Hold => Fixture::Hold(p0),
                FixtureSpec::Carry => Fixture::Carry(self.entry_chair.inverse().act_point(&p0)),
                FixtureSpec::Free => Fixture::Free,
                FixtureSpec::Line { to } => {
                    let g = self.point(&to, door)?;
                    let len = (g - p0).norm();
                    let d = if len > 1e-9 { (g - p0) / len } else { Vector3::x() };
                    Fixture::Line { p0, d, len, s: 0.0 }
                }
                FixtureSpec::Ray { dir, length } => Fixture::Line { p0, d: self.dir(&dir, door)?, len: length, s: 0.0 },
                FixtureSpec::Arc { center, axis, toward, max_angle, refine } => {
                    let c = self.point(&center, door)?;
                    let mut a = self.dir(&axis, door)?;
                    let r0 = p0 - c;
                    let r0 = r0 - a * a.dot(&r0);
                    if a.cross(&r0).dot(&self.dir(&toward, door)?) < 0.0 {
                        a = -a;
                    }
                    let fit = match refine {
                        Some(spec) => {
                            let u = self.dir(&spec.along, door)?;
                            let u = (u - a * a.dot(&u)).normalize();
                            let frame = if center.frame == FrameRef::Pivot { 1 } else { 0 };
                            Some(CentreFit {
                                spec,
                                c0: c,
                                u,
                                g0: inp.p_hand,
                                saa: 0.0,
                                sab: 0.0,
                                sagitta: 0.0,
                                frame,
                                shift0: self.frame_shift[frame],
                                shift: Vector3::zeros(),
                            })
                        }
                        None => None,
                    };
                    Fixture::Arc { c, a: Unit::new_normalize(a), r0, theta: 0.0, max: max_angle, fit }
                }
                FixtureSpec::Plane { normal } => Fixture::Plane { n: self.dir(&normal, door)? },
            })
        })();
        self.fixture = match built {
            Some(f) => f,
            None => {
                self.error = Some("the state needs a door estimate and there is none");
                self.outcome = Some(Outcome::Failure);
                Fixture::Hold(self.fail_from(inp))
            }
        };
        self.goal = None;
        if let PlatformSpec::Approach { at, heading } = platform {
            let push = door.map(|d| d.door.rot.column(1).into_owned());
            let face = match heading {
                Some(h) => self.dir(&h, door),
                None => push,
            };
            match (self.point(&at, door), face) {
                (Some(g), Some(f)) if f.x.hypot(f.y) > 1e-9 => {
                    let h = f.y.atan2(f.x);
                    self.goal = Some(([g.x, g.y, h], 0));
                    self.line = Some(([g.x, g.y], h));
                }
                _ => {
                    self.error = Some("the approach needs a door estimate and there is none");
                    self.outcome = Some(Outcome::Failure);
                    self.fixture = Fixture::Hold(self.fail_from(inp));
                }
            }
        }
        if matches!(platform, PlatformSpec::Forward { .. }) && self.line.is_none() {
            let h = heading(inp.x_fc);
            let h = door.map(|d| d.door.rot.column(1)).map(|p| p.y.atan2(p.x)).unwrap_or(h);
            self.line = Some(([inp.x_fc.trans.x, inp.x_fc.trans.y], h));
        }
    }

    fn condition(&self, c: &Condition, inp: &TaskInput) -> bool {
        match *c {
            Condition::Detected => inp.door.is_some() && !self.looking,
            Condition::HeadSwitch => inp.presses != self.presses_at_entry,
            Condition::Holding => inp.grasp == Grasp::Holding,
            Condition::Released => inp.grasp == Grasp::Open,
            Condition::GraspMissed => inp.grasp == Grasp::ClosedEmpty,
            Condition::AtGoal(tol) => match self.fixture {
                Fixture::Line { p0, d, len, .. } => (inp.p_hand - (p0 + d * len)).norm() <= tol,
                Fixture::Hold(p) => (inp.p_hand - p).norm() <= tol,
                _ => false,
            },
            Condition::Progress(v) => self.progress >= v,
            Condition::Aligned([pt, ht]) => match self.goal {
                Some((g, phase)) => {
                    let e = (inp.x_fc.trans.x - g[0]).hypot(inp.x_fc.trans.y - g[1]);
                    phase == 2 && e <= pt && wrap_angle(g[2] - heading(inp.x_fc)).abs() <= ht
                }
                None => false,
            },
            Condition::PastDoor(dist) => match inp.door {
                Some(d) => {
                    let push = d.door.rot.column(1);
                    let rel = inp.x_fc.trans - d.door.trans;
                    rel.x * push.x + rel.y * push.y >= dist
                }
                None => false,
            },
            Condition::After(s) => (inp.tick.saturating_sub(self.entered_tick)) as f64 * inp.dt >= s,
            Condition::Stalled(s) => (inp.tick.saturating_sub(self.best.1)) as f64 * inp.dt >= s,
            Condition::StalledPast([p, s]) => self.best.0 >= p && (inp.tick.saturating_sub(self.best.1)) as f64 * inp.dt >= s,
        }
    }

    /// The measured progress along the fixture.
    fn measure(&self, p: &Vector3<f64>) -> f64 {
        match self.fixture {
            Fixture::Line { p0, d, .. } => (p - p0).dot(&d),
            Fixture::Arc { c, a, r0, .. } => {
                let r = p - c;
                let r = r - a.into_inner() * a.dot(&r);
                a.dot(&r0.cross(&r)).atan2(r0.dot(&r))
            }
            _ => 0.0,
        }
    }

    /// One tick: transitions, the fixture's target and the platform's command.
    pub fn update(&mut self, inp: &TaskInput) -> TaskOutput {
        if !self.started {
            self.started = true;
            self.target = inp.p_hand;
            let s = self.state;
            self.enter(s, inp);
        }
        if self.outcome.is_none() {
            let hit = self.spec.state[self.state]
                .transition
                .iter()
                .find(|t| self.condition(&t.when, inp))
                .and_then(|t| self.spec.state_index(&t.to));
            if let Some(i) = hit {
                self.enter(i, inp);
            }
        }
        let s = &self.spec.state[self.state];
        let (map, hand, platform, boundaries, orient, hand_axis) = (s.map, s.hand, s.platform, s.boundaries, s.orient, s.hand_axis);
        let hand_axis = hand_axis.and_then(|h| self.dir(&h, inp.door)).map(|d| (d, self.spec.turn_rate));
        let dt = inp.dt;
        let speed = s.speed.unwrap_or(self.spec.speed);
        let v_user = inp.x_fc.rot * Vector3::from(inp.axes) * speed;
        let along = |t: &Vector3<f64>| match map {
            CommandMap::Project => v_user.dot(t),
            CommandMap::Forward => inp.axes[0] * speed,
            CommandMap::Down => -inp.axes[2] * speed,
            CommandMap::Auto => speed,
        };
        let measured = self.measure(&inp.p_hand);
        let lead = s.lead_max.unwrap_or(self.spec.lead_max);
        let active = self.outcome.is_none();
        let mut turn = None;
        match &mut self.fixture {
            Fixture::Hold(p) => self.target = *p,
            Fixture::Carry(p_c) => self.target = inp.x_fc.act_point(p_c),
            Fixture::Free => {
                if active {
                    self.target += v_user * dt;
                }
            }
            Fixture::Line { p0, d, len, s } => {
                if active {
                    *s = (*s + along(d) * dt).clamp(0.0, *len).min(measured + lead);
                }
                self.target = *p0 + *d * *s;
            }
            Fixture::Arc { c, a, r0, theta, max, fit } => {
                if let Some(f) = fit.as_mut() {
                    let fitting = (inp.tick.saturating_sub(self.entered_tick)) as f64 * dt <= f.spec.window;
                    if active && inp.grasp == Grasp::Holding && fitting {
                        if let Some(s) = f.add(&inp.p_hand, &a.into_inner()) {
                            // The centre moves to the fit at a bounded rate, the arc's start
                            // with it (the hand's first point is on the true circle).
                            let goal = f.c0 + f.u * s;
                            let found = f.c0 + f.shift;
                            let step = goal - found;
                            let n = step.norm();
                            let max_step = f.spec.rate * dt;
                            f.shift += if n > max_step { step * (max_step / n) } else { step };
                            *c = f.c0 + f.shift;
                            let g = f.g0 - *c;
                            *r0 = g - a.into_inner() * a.dot(&g);
                            self.frame_shift[f.frame] = f.shift0 + f.shift;
                        }
                    }
                }
                let r = r0.norm().max(1e-3);
                let tangent = Rotation3::from_axis_angle(a, *theta) * a.cross(r0) / r;
                if active {
                    let before = *theta;
                    *theta = (*theta + along(&tangent) / r * dt).clamp(0.0, *max).min(measured + lead / r);
                    if orient == OrientSpec::Fixture {
                        turn = Some((a.into_inner(), *theta - before));
                    }
                }
                self.target = *c + Rotation3::from_axis_angle(a, *theta) * *r0 + (self.target - *c).dot(a) * a.into_inner();
            }
            Fixture::Plane { n } => {
                if active {
                    self.target += (v_user - *n * n.dot(&v_user)) * dt;
                }
            }
        }
        // A failed task's hand yields to the push it senses (see `TaskSpec::back_off`).
        if self.outcome == Some(Outcome::Failure) {
            let f = inp.f_hand;
            let n = f.norm();
            if self.yield_left > 0.0 && n > YIELD_FORCE && n.is_finite() {
                let step = (self.spec.speed * dt).min(self.yield_left);
                self.yielded += f * (step / n);
                self.yield_left -= step;
            }
        }
        // (Added to the output only: the fixtures that integrate `target` must not take it.)
        let target = self.target + self.yielded;
        self.progress = measured;
        if measured > self.best.0 + STALL_STEP {
            self.best = (measured, inp.tick);
        }
        let d = self.spec.drive;
        let th = heading(inp.x_fc);
        let platform = match platform {
            PlatformSpec::Stop => PlatformCmd::Stop,
            PlatformSpec::Free => PlatformCmd::Wbc,
            PlatformSpec::Forward { v_max } => {
                let ([lx, ly], lh) = self.line.unwrap_or(([inp.x_fc.trans.x, inp.x_fc.trans.y], th));
                // Signed lateral offset from the passing line (left positive), steered back.
                let e = -(inp.x_fc.trans.x - lx) * lh.sin() + (inp.x_fc.trans.y - ly) * lh.cos();
                let h_ref = lh - (d.k_lateral * e).atan();
                PlatformCmd::Forward((d.k_heading * wrap_angle(h_ref - th)).clamp(-d.w_max, d.w_max), v_max.unwrap_or(f64::INFINITY))
            }
            PlatformSpec::Approach { .. } => match &mut self.goal {
                None => PlatformCmd::Stop,
                Some((g, phase)) => {
                    let (dx, dy) = (g[0] - inp.x_fc.trans.x, g[1] - inp.x_fc.trans.y);
                    let rho = dx.hypot(dy);
                    let bearing = wrap_angle(dy.atan2(dx) - th);
                    if *phase < 2 && rho < d.position_tolerance {
                        *phase = 2;
                    }
                    if *phase == 0 && bearing.abs() < d.turn_tolerance {
                        *phase = 1;
                    }
                    if *phase == 1 && bearing.abs() > std::f64::consts::FRAC_PI_2 {
                        *phase = 2; // passed the goal
                    }
                    let w = |e: f64| (d.k_heading * e).clamp(-d.w_max, d.w_max);
                    match *phase {
                        0 => PlatformCmd::Drive([0.0, w(bearing)]),
                        1 => PlatformCmd::Drive([(d.k_position * rho * bearing.cos()).min(d.v_max), w(bearing)]),
                        _ => PlatformCmd::Drive([0.0, w(wrap_angle(g[2] - th))]),
                    }
                }
            },
        };
        let platform = if self.outcome.is_some() && !matches!(platform, PlatformCmd::Stop) { PlatformCmd::Stop } else { platform };
        if self.aborted {
            return TaskOutput {
                target,
                hand: HandSpec::Open,
                platform: PlatformCmd::Stop,
                boundaries,
                orient,
                hand_axis: None,
                turn: None,
                unload: std::mem::take(&mut self.unload),
            };
        }
        let unload = std::mem::take(&mut self.unload);
        TaskOutput { target, hand, platform, boundaries, orient, hand_axis, turn, unload }
    }
}

/// `r` turned by the smallest rotation that brings its z axis toward the unit direction `d`,
/// by at most `max_step` rad (no allocation). Opposite axes turn about `r`'s x axis.
pub fn turn_axis_toward(r: &nalgebra::Matrix3<f64>, d: &Vector3<f64>, max_step: f64) -> nalgebra::Matrix3<f64> {
    let z = r.column(2).into_owned();
    let d = d.normalize();
    let cross = z.cross(&d);
    let angle = cross.norm().atan2(z.dot(&d));
    if !(angle > 1e-12) || !max_step.is_finite() {
        return *r;
    }
    let axis = if cross.norm() > 1e-9 { Unit::new_normalize(cross) } else { Unit::new_normalize(r.column(0).into_owned()) };
    *Rotation3::from_axis_angle(&axis, angle.min(max_step.max(0.0))).matrix() * r
}

/// The configuration's boundaries with a state's override applied.
pub fn boundaries_with(base: &BoundaryConfig, o: Option<[f64; 4]>) -> BoundaryConfig {
    match o {
        Some([x_min, r_x, y_min, y_max]) => BoundaryConfig { x_min, r_x, y_min, y_max, ..*base },
        None => *base,
    }
}
