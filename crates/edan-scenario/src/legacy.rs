//! Recordings made before recordings carried the robot's description (edan up to the
//! change that separated the robot program from the simulator): their metadata holds the
//! configuration without its `[hardware]` table, with `daemon.scene`, and no URDF; the
//! controller then took the chair's input map, encoders and analog port from the scene and
//! the URDF from the scene's robot. [`upgrade`] rebuilds the new metadata from exactly
//! those recorded values, so such a recording replays bit for bit with the controller it
//! ran with. This is the simulator's crate's business: only it reads scenes.

use edan_runtime::record::RunInfo;
use edan_sim::scene::Scene;
use std::path::Path;

/// Whether `info` is of a recording made before the URDF was recorded, or before the
/// configuration had its `[control.protection]` table (the seated user's body model) or its
/// `[control.contact]` table (the unexpected-contact stop).
pub fn is_legacy(info: &RunInfo) -> bool {
    pre_urdf(info) || LATER_TABLES.iter().any(|t| lacks(info, t))
}

/// The `[control]` tables added after recordings were made; a configuration without one ran
/// a controller without that part, replayed with `enabled = false`.
const LATER_TABLES: [&str; 2] = ["protection", "contact"];

fn pre_urdf(info: &RunInfo) -> bool {
    info.urdf.is_empty() && !info.scene_toml.is_empty() && !info.config_toml.is_empty()
}

fn lacks(info: &RunInfo, table: &str) -> bool {
    let Ok(cfg) = toml::from_str::<toml::Table>(&info.config_toml) else { return false };
    cfg.get("control").and_then(|c| c.as_table()).is_some_and(|c| !c.contains_key(table))
}

/// The configuration with `[control.<table>] enabled = false` added: the protection (before
/// it, the controller had only the paper's check on the hand's horizontal distance to the seat
/// point) and the contact stop (before it, none).
fn with_disabled(config_toml: &str, table: &str) -> crate::Result<String> {
    let mut cfg: toml::Table = toml::from_str(config_toml).map_err(|e| err(format!("recorded configuration: {e}")))?;
    if let Some(toml::Value::Table(c)) = cfg.get_mut("control") {
        let mut p = toml::Table::new();
        p.insert("enabled".into(), toml::Value::Boolean(false));
        c.insert(table.into(), toml::Value::Table(p));
    }
    toml::to_string(&cfg).map_err(|e| err(format!("recorded configuration: {e}")))
}

fn err(what: String) -> crate::Error {
    crate::Error::Scenario { path: "recorded metadata (an older recording)".into(), what }
}

/// The metadata of an old recording in today's form: `[control.protection]` and
/// `[control.contact]` with `enabled = false` where it had none (the controller it ran with had neither part);
/// `[hardware]` from the recorded scene (what that controller used), `daemon.scene` moved to
/// `[backend.sim]`, and the URDF the scene named read from this checkout (the packaged one
/// when the recorded path is gone). A recording that is not old comes back unchanged.
pub fn upgrade(info: &RunInfo) -> crate::Result<RunInfo> {
    let mut info = info.clone();
    for table in LATER_TABLES {
        if lacks(&info, table) {
            info.config_toml = with_disabled(&info.config_toml, table)?;
        }
    }
    if !pre_urdf(&info) {
        return Ok(info);
    }
    let info = &info;
    let mut scene = Scene::parse(&info.scene_toml, "recorded scene")?;
    scene.dir = Path::new(&info.scene_path).parent().map(Path::to_path_buf).unwrap_or_default();
    let mut cfg: toml::Table = toml::from_str(&info.config_toml).map_err(|e| err(format!("recorded configuration: {e}")))?;
    let urdf_path = match scene.urdf_path() {
        Ok(p) if p.exists() => p,
        _ => edan_model::edan::default_urdf_path().map_err(|e| err(e.to_string()))?,
    };
    let urdf = std::fs::read_to_string(&urdf_path).map_err(|e| err(format!("the scene's URDF {}: {e}", urdf_path.display())))?;
    let pm = &scene.power_module.input_map;
    let hardware = format!(
        "urdf = {:?}\n[encoders]\ncounts_per_rev = {}\nsign = [{}, {}]\n[analog_port]\nreference_volts = {:?}\nswing_volts = {:?}\nfault_volts = {:?}\n\
         [chair_map]\ndeadband = {:?}\nshaping_exponent = {:?}\nmax_forward = {:?}\nmax_reverse = {:?}\nmax_turn = {:?}\nturn_at_max_speed = {:?}\n",
        urdf_path.display().to_string(),
        scene.encoders.counts_per_rev,
        scene.encoders.sign[0],
        scene.encoders.sign[1],
        scene.analog_port.reference_volts,
        scene.analog_port.swing_volts,
        scene.analog_port.fault_volts,
        pm.deadband,
        pm.shaping_exponent,
        pm.max_forward,
        pm.max_reverse,
        pm.max_turn,
        pm.turn_at_max_speed,
    );
    let hardware: toml::Table = toml::from_str(&hardware).map_err(|e| err(format!("hardware: {e}")))?;
    cfg.insert("hardware".into(), toml::Value::Table(hardware));
    if let Some(toml::Value::Table(d)) = cfg.get_mut("daemon") {
        if let Some(scene_key) = d.remove("scene") {
            let mut sim = toml::Table::new();
            sim.insert("scene".into(), scene_key);
            let mut backend = toml::Table::new();
            backend.insert("sim".into(), toml::Value::Table(sim));
            cfg.insert("backend".into(), toml::Value::Table(backend));
        }
    }
    let config_toml = toml::to_string(&cfg).map_err(|e| err(format!("recorded configuration: {e}")))?;
    Ok(RunInfo { config_toml, urdf, urdf_path: urdf_path.display().to_string(), ..info.clone() })
}
