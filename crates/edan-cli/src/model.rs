//! `edan model`: load, validate and print the arm model.

use anyhow::{Context, Result, bail};
use edan_model::platform::PlatformParams;
use edan_model::*;
use serde_json::json;
use std::path::PathBuf;

pub fn model_cmd(urdf: Option<PathBuf>, q: Option<Vec<f64>>, as_json: bool) -> Result<()> {
    let path = match urdf {
        Some(p) => p,
        None => edan::default_urdf_path()?,
    };
    let arm = Model::from_urdf_file_with(&path, &edan::arm_options()).with_context(|| format!("loading {}", path.display()))?;
    let q = q.unwrap_or_else(|| vec![0.0; arm.nv()]);
    if q.len() != arm.nv() {
        bail!("--q has {} values, the arm has {} joints", q.len(), arm.nv());
    }
    for (k, (qi, j)) in q.iter().zip(arm.joints.iter().skip(1)).enumerate() {
        if !qi.is_finite() {
            bail!("--q value {k} ({}) is not a finite number", j.name);
        }
        if *qi < j.lower || *qi > j.upper {
            bail!("--q value {k} = {qi} rad is outside {}'s limits [{}, {}]", j.name, j.lower, j.upper);
        }
    }
    let mut data = Data::new(&arm);
    let v = vec![0.0; arm.nv()];
    compute_all_terms(&arm, &mut data, &q, &v);
    update_frame_placements(&arm, &mut data);
    let ee = data.o_mf[arm.frame_id(edan::FRAME_EE)?];
    let elbow = data.o_mf[arm.frame_id(edan::FRAME_ELBOW)?];
    let platform = PlatformParams::from_model(&arm)?;
    let full = Model::from_urdf_file(&path)?;
    if as_json {
        let joints: Vec<_> = arm
            .joints
            .iter()
            .skip(1)
            .map(|j| json!({"name": j.name, "lower": j.lower, "upper": j.upper, "velocity": j.velocity_limit, "effort": j.effort_limit}))
            .collect();
        let out = json!({
            "name": arm.name,
            "nv": arm.nv(),
            "total_mass_kg": full.total_mass(),
            "joints": joints,
            "frames": arm.frames.iter().map(|f| f.name.clone()).collect::<Vec<_>>(),
            "platform": {"wheel_radius": platform.wheel_radius, "track": platform.track},
            "q": q,
            "x_ee_in_chair": ee.to_homogeneous(),
            "p_elbow_in_chair": [elbow.trans.x, elbow.trans.y, elbow.trans.z],
            "gravity_torques": data.g.iter().collect::<Vec<_>>(),
            "mass_matrix_diagonal": data.m.diagonal().iter().collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&out)?);
        return Ok(());
    }
    println!("model '{}' from {}", arm.name, path.display());
    println!("  total mass {:.2} kg; arm model: {} joints, root '{}' (frame C)", full.total_mass(), arm.nv(), arm.root_link);
    println!("  platform: wheel radius {:.3} m, track {:.3} m", platform.wheel_radius, platform.track);
    println!("  {:<12} {:>9} {:>9} {:>9} {:>8} {:>9} {:>9}", "joint", "lower°", "upper°", "vmax°/s", "τmax", "q°", "g N·m");
    for (k, j) in arm.joints.iter().skip(1).enumerate() {
        println!(
            "  {:<12} {:>9.1} {:>9.1} {:>9.1} {:>8.1} {:>9.2} {:>9.3}",
            j.name,
            j.lower.to_degrees(),
            j.upper.to_degrees(),
            j.velocity_limit.to_degrees(),
            j.effort_limit,
            q[k].to_degrees(),
            data.g[k]
        );
    }
    println!("  end-effector (tcp) in C: p = [{:.4}, {:.4}, {:.4}] m", ee.trans.x, ee.trans.y, ee.trans.z);
    println!("  elbow in C:              p = [{:.4}, {:.4}, {:.4}] m", elbow.trans.x, elbow.trans.y, elbow.trans.z);
    println!("  M diagonal: {:?}", data.m.diagonal().iter().map(|x| (x * 1e4).round() / 1e4).collect::<Vec<_>>());
    Ok(())
}
