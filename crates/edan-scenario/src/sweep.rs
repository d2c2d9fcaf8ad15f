//! Robustness sweeps: the same scenario over seeded variations of its door (nearer or
//! farther, to either side, rotated, wider or narrower, its lever higher or lower), depth
//! noise, hinge friction and the door's closer, and of the robot itself (a plant drawn from
//! the scene's `[plant]` ranges, or the typical spread of a built robot when the scene has
//! none: `edan_sim::plant::PlantConfig::typical`), run in parallel. Without the door (`vary_door = false`) it is the scenario over seeded plants
//! (`edan plants`: the paper's experiments on robots the controller does not know exactly).

use crate::scenario::{self, LoadedScenario, RunOutcome};
use edan_sim::scene::Scene;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

/// The ranges varied (issue 6 and `../shared/ROBOT.md`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ranges {
    /// Door shift toward (−) or away from (+) the chair's start, m.
    pub nearer_farther: f64,
    /// Door shift to either side, m.
    pub sideways: f64,
    /// Door rotation about the opening's centre, rad.
    pub yaw: f64,
    /// Depth noise at 1 m, m (from, to).
    pub noise_at_1m: [f64; 2],
    /// Hinge friction, N·m (from, to).
    pub hinge_friction: [f64; 2],
    /// The share of doors with a closer (`ROBOT.md`: "optional"), 0 to 1.
    pub closer_share: f64,
    /// The closer's torque near closed where there is one, N·m (from, to).
    pub closer: [f64; 2],
    /// The leaf's width, m (from, to): the opening's width with it (the wall beyond the free
    /// edge moves). From 0.93 m: the system's 0.84 m, the open leaf's 0.04 m standing in the
    /// opening and 2.5 cm each side for the passing line; to 1.05 m, a wide accessible leaf.
    pub width: [f64; 2],
    /// The lever's height above the floor, m (from, to): `ROBOT.md`'s 0.85-1.05 m.
    pub handle_height: [f64; 2],
    /// Vary the door (and the depth noise): the door sweep. Off: only the run's seed and the
    /// plant vary.
    pub vary_door: bool,
    /// Vary the robot (the plant) with the run's seed.
    pub plants: bool,
    /// Calibrate each run's odometry on its own robot before the run
    /// ([`crate::calibrate::calibrate_in_sim`]) and then its input map
    /// ([`crate::chair_calibration::calibrate_in_sim`]), as on a new chair.
    pub calibrate: bool,
}

impl Default for Ranges {
    fn default() -> Self {
        Ranges {
            nearer_farther: 0.3,
            sideways: 0.2,
            yaw: 10f64.to_radians(),
            noise_at_1m: [0.002, 0.006],
            hinge_friction: [0.5, 2.0],
            closer_share: 0.5,
            closer: [10.0, 25.0],
            width: [0.93, 1.05],
            handle_height: [0.85, 1.05],
            vary_door: true,
            // Every sweep is on robots the controller does not know exactly (issue 19);
            // `edan sweep --nominal-robot` runs the scene's own robot instead.
            plants: true,
            calibrate: false,
        }
    }
}

/// One variation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Variation {
    /// Its index in the sweep.
    pub index: u32,
    /// Seed of the run (sensor noise, RANSAC).
    pub seed: u64,
    /// Door shift in the floor frame (x: farther, y: to the left), m.
    pub shift: [f64; 2],
    /// Door rotation, rad.
    pub yaw: f64,
    /// Depth noise at 1 m, m.
    pub noise_at_1m: f64,
    /// Hinge friction, N·m.
    pub hinge_friction: f64,
    /// The closer's torque, N·m (0: no closer).
    pub closer_torque: f64,
    /// The leaf's width, m.
    pub width: f64,
    /// The lever's height, m.
    pub handle_height: f64,
    /// Whether the door fields apply.
    pub door: bool,
    /// Whether the robot is a plant drawn with `seed` (else the scene's own).
    pub plant: bool,
}

fn splitmix(x: &mut u64) -> f64 {
    *x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *x;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

impl Variation {
    /// The `index`-th variation of a sweep with `base_seed`, uniform in `r`.
    pub fn draw(index: u32, base_seed: u64, r: &Ranges) -> Variation {
        let mut s = base_seed.wrapping_mul(1_000_003).wrapping_add(index as u64);
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * splitmix(&mut s);
        Variation {
            index,
            seed: base_seed.wrapping_add(index as u64),
            shift: [u(-r.nearer_farther, r.nearer_farther), u(-r.sideways, r.sideways)],
            yaw: u(-r.yaw, r.yaw),
            noise_at_1m: u(r.noise_at_1m[0], r.noise_at_1m[1]),
            hinge_friction: u(r.hinge_friction[0], r.hinge_friction[1]),
            // Drawn after the others: the earlier fields of a variation stay what they were.
            closer_torque: if u(0.0, 1.0) < r.closer_share { u(r.closer[0], r.closer[1]) } else { 0.0 },
            width: u(r.width[0], r.width[1]),
            handle_height: u(r.handle_height[0], r.handle_height[1]),
            door: r.vary_door,
            plant: r.plants,
        }
    }

    /// Apply to a scene: the leaf's width and the lever's height set (the walls beyond the
    /// leaf's free edge moved with it), then walls and door moved rigidly about the opening's
    /// centre; the robot drawn from the scene's `[plant]` ranges with the run's seed, or from the typical
    /// spread where the scene has none.
    pub fn apply(&self, scene: &mut Scene) -> crate::Result<()> {
        scene.sim.seed = self.seed;
        if self.plant && scene.plant.is_nominal() {
            scene.plant = edan_sim::plant::PlantConfig::typical();
        }
        if !self.door {
            return Ok(());
        }
        let d = scene.door.as_mut().ok_or(crate::Error::Sweep { what: "the scene has no door to vary".into() })?;
        let n = d.along[0].hypot(d.along[1]);
        // A wider or narrower leaf: the walls beyond its free edge move with the edge.
        let u = [d.along[0] / n, d.along[1] / n];
        let dw = self.width - d.width;
        for w in &mut scene.walls {
            if (w.center[0] - d.hinge[0]) * u[0] + (w.center[1] - d.hinge[1]) * u[1] > 0.5 * d.width {
                w.center[0] += u[0] * dw;
                w.center[1] += u[1] * dw;
            }
        }
        d.width = self.width;
        d.handle_height = self.handle_height;
        let c = [d.hinge[0] + d.along[0] / n * 0.5 * d.width, d.hinge[1] + d.along[1] / n * 0.5 * d.width];
        let (s, co) = self.yaw.sin_cos();
        let map = |p: [f64; 2]| {
            let (x, y) = (p[0] - c[0], p[1] - c[1]);
            [c[0] + co * x - s * y + self.shift[0], c[1] + s * x + co * y + self.shift[1]]
        };
        d.hinge = map(d.hinge);
        d.along = [co * d.along[0] - s * d.along[1], s * d.along[0] + co * d.along[1]];
        d.hinge_friction = self.hinge_friction;
        d.closer_torque = self.closer_torque;
        for w in &mut scene.walls {
            let p = map([w.center[0], w.center[1]]);
            w.center[0] = p[0];
            w.center[1] = p[1];
            w.yaw += self.yaw;
        }
        scene.camera.noise_at_1m = self.noise_at_1m;
        Ok(())
    }
}

impl Variation {
    /// The scene file's `text` with this variation written into it, as [`Self::apply`] made
    /// `applied` from it: the seed, the door and the walls where they were moved to, the depth
    /// noise, and the drawn plant's table — what a recording of the run carries as its scene,
    /// so that the recorded scene is the world the run had (`edan sim run` of it runs it again).
    pub fn scene_text(&self, text: &str, applied: &Scene) -> crate::Result<String> {
        let bad = |what: String| crate::Error::Sweep { what: format!("the varied scene's text: {what}") };
        let mut t: toml::Table = toml::from_str(text).map_err(|e| bad(e.to_string()))?;
        let table = |t: &mut toml::Table, key: &str| -> crate::Result<toml::Table> {
            match t.remove(key) {
                Some(toml::Value::Table(x)) => Ok(x),
                None => Ok(toml::Table::new()),
                Some(_) => Err(bad(format!("[{key}] is not a table"))),
            }
        };
        let float2 = |v: [f64; 2]| toml::Value::Array(v.iter().map(|x| toml::Value::Float(*x)).collect());
        let mut sim = table(&mut t, "sim")?;
        sim.insert("seed".into(), toml::Value::Integer(applied.sim.seed as i64));
        t.insert("sim".into(), toml::Value::Table(sim));
        if self.plant {
            let plant = toml::Table::try_from(&applied.plant).map_err(|e| bad(e.to_string()))?;
            t.insert("plant".into(), toml::Value::Table(plant));
        }
        if self.door {
            let d = applied.door.as_ref().ok_or_else(|| bad("the scene has no door".into()))?;
            let mut door = table(&mut t, "door")?;
            door.insert("hinge".into(), float2(d.hinge));
            door.insert("along".into(), float2(d.along));
            door.insert("hinge_friction".into(), toml::Value::Float(d.hinge_friction));
            door.insert("closer_torque".into(), toml::Value::Float(d.closer_torque));
            door.insert("width".into(), toml::Value::Float(d.width));
            door.insert("handle_height".into(), toml::Value::Float(d.handle_height));
            t.insert("door".into(), toml::Value::Table(door));
            let walls: Vec<toml::Value> = match t.remove("walls") {
                Some(toml::Value::Array(w)) => w,
                _ => Vec::new(),
            };
            if walls.len() != applied.walls.len() {
                return Err(bad("the walls do not match the varied scene's".into()));
            }
            let walls = walls
                .into_iter()
                .zip(&applied.walls)
                .map(|(w, a)| {
                    let mut w = match w {
                        toml::Value::Table(w) => w,
                        _ => toml::Table::new(),
                    };
                    w.insert("center".into(), toml::Value::Array(a.center.iter().map(|x| toml::Value::Float(*x)).collect()));
                    w.insert("yaw".into(), toml::Value::Float(a.yaw));
                    toml::Value::Table(w)
                })
                .collect();
            t.insert("walls".into(), toml::Value::Array(walls));
            let mut camera = table(&mut t, "camera")?;
            camera.insert("noise_at_1m".into(), toml::Value::Float(applied.camera.noise_at_1m));
            t.insert("camera".into(), toml::Value::Table(camera));
        }
        let out = toml::to_string(&t).map_err(|e| bad(e.to_string()))?;
        Ok(format!(
            "# The scene of sweep variation {} (seed {}): the scene file with the variation written in.\n{out}",
            self.index, self.seed
        ))
    }
}

/// One run of a sweep.
#[derive(Debug)]
pub struct SweepRun {
    /// The variation.
    pub variation: Variation,
    /// Its outcome, or why it could not run.
    pub outcome: crate::Result<RunOutcome>,
}

/// Run `runs` variations of `sc` on `jobs` threads; `progress(done, runs)` after each.
pub fn sweep(
    sc: &LoadedScenario,
    runs: u32,
    base_seed: u64,
    ranges: &Ranges,
    jobs: usize,
    progress: &(dyn Fn(u32, u32) + Sync),
) -> Vec<SweepRun> {
    let all: Vec<u32> = (0..runs).collect();
    sweep_indices(sc, &all, base_seed, ranges, jobs, None, progress)
}

/// Run the variations `indices` of a sweep with `base_seed` (the same variation as in the
/// full sweep: a failed run is re-run alone by its index), each recorded to
/// `record_dir/run_<index>.mcap` when a directory is given.
pub fn sweep_indices(
    sc: &LoadedScenario,
    indices: &[u32],
    base_seed: u64,
    ranges: &Ranges,
    jobs: usize,
    record_dir: Option<&Path>,
    progress: &(dyn Fn(u32, u32) + Sync),
) -> Vec<SweepRun> {
    let runs = indices.len() as u32;
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let out = Mutex::new(Vec::with_capacity(indices.len()));
    std::thread::scope(|s| {
        for _ in 0..jobs.max(1) {
            s.spawn(|| {
                loop {
                    let k = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&i) = indices.get(k) else { break };
                    let v = Variation::draw(i, base_seed, ranges);
                    let mut one = sc.clone();
                    let file = record_dir.map(|d| d.join(format!("run_{i}.mcap")));
                    let outcome = v
                        .apply(&mut one.scene)
                        .and_then(|_| {
                            one.scene_text = v.scene_text(&sc.scene_text, &one.scene)?;
                            if ranges.calibrate {
                                let (cal, _) = crate::calibrate::calibrate_in_sim(&one, Some(v.seed))
                                    .map_err(|e| crate::Error::Sweep { what: format!("calibration: {e}") })?;
                                one.config = one.config.with_odometry_calibration(&cal, "the calibrated configuration")?;
                                // Then the input map, read through the calibrated odometry.
                                let (map, _) = crate::chair_calibration::calibrate_in_sim(&one, v.seed)
                                    .map_err(|e| crate::Error::Sweep { what: format!("chair calibration: {e}") })?;
                                one.config = one.config.with_chair_map(&map, "the calibrated configuration")?;
                            }
                            Ok(())
                        })
                        .and_then(|_| scenario::run(&one, Some(v.seed), file.as_deref(), &mut |_| {}));
                    out.lock().unwrap_or_else(|e| e.into_inner()).push(SweepRun { variation: v, outcome });
                    progress(done.fetch_add(1, Ordering::SeqCst) as u32 + 1, runs);
                }
            });
        }
    });
    let mut v = out.into_inner().unwrap_or_else(|e| e.into_inner());
    v.sort_by_key(|r| r.variation.index);
    v
}
