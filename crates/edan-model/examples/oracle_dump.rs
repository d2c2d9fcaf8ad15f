//! Evaluate edan-model on configurations read from stdin and print the results as JSON, for
//! the Pinocchio comparison in `tests/python/test_pinocchio.py`.
//!
//! Input: `{"urdf": path, "model": "arm"|"whole_body", "frames": [names], "samples": [{"q":[..],"v":[..],"a":[..]}]}`.
//! Output: one object per sample with placements, Jacobians (three reference frames), their
//! time variation, M, C, C·v, g, RNEA, nle and forward dynamics (`fd`, the sample's `a` as torques).

use edan_model::*;
use nalgebra::Matrix6xX;
use serde_json::{Value, json};
use std::io::Read;

fn mat(m: &nalgebra::DMatrix<f64>) -> Value {
    json!((0..m.nrows()).map(|r| (0..m.ncols()).map(|c| m[(r, c)]).collect::<Vec<_>>()).collect::<Vec<_>>())
}
fn mat6(m: &Matrix6xX<f64>) -> Value {
    json!((0..6).map(|r| (0..m.ncols()).map(|c| m[(r, c)]).collect::<Vec<_>>()).collect::<Vec<_>>())
}
fn vecj(v: &nalgebra::DVector<f64>) -> Value {
    json!(v.iter().copied().collect::<Vec<_>>())
}
fn floats(v: &Value) -> Vec<f64> {
    v.as_array().expect("array").iter().map(|x| x.as_f64().expect("number")).collect()
}

fn main() -> Result<()> {
    let mut s = String::new();
    std::io::stdin().read_to_string(&mut s).expect("stdin");
    let input: Value = serde_json::from_str(&s).expect("json input");
    let opts = match input["model"].as_str().unwrap_or("arm") {
        "whole_body" => edan::whole_body_options(),
        _ => edan::arm_options(),
    };
    let model = Model::from_urdf_file_with(input["urdf"].as_str().expect("urdf"), &opts)?;
    let mut data = Data::new(&model);
    let frames: Vec<(String, usize)> = input["frames"]
        .as_array()
        .expect("frames")
        .iter()
        .map(|f| {
            let n = f.as_str().expect("frame name").to_string();
            let id = model.frame_id(&n)?;
            Ok((n, id))
        })
        .collect::<Result<_>>()?;
    let mut out = Vec::new();
    let mut j = Matrix6xX::zeros(model.nv());
    for smp in input["samples"].as_array().expect("samples") {
        let (q, v, a) = (floats(&smp["q"]), floats(&smp["v"]), floats(&smp["a"]));
        let mut o = serde_json::Map::new();
        forward_kinematics_vel(&model, &mut data, &q, &v);
        update_frame_placements(&model, &mut data);
        let mut fr = serde_json::Map::new();
        for (name, id) in &frames {
            let x = data.o_mf[*id];
            let mut e = serde_json::Map::new();
            e.insert("placement".into(), json!(x.to_homogeneous()));
            for (tag, rf) in
                [("local", ReferenceFrame::Local), ("world", ReferenceFrame::World), ("lwa", ReferenceFrame::LocalWorldAligned)]
            {
                compute_frame_jacobian(&model, &mut data, *id, rf, &mut j);
                e.insert(format!("J_{tag}"), mat6(&j));
                compute_frame_jacobian_time_variation(&model, &mut data, *id, rf, &mut j);
                e.insert(format!("dJ_{tag}"), mat6(&j));
                e.insert(format!("v_{tag}"), json!(frame_velocity(&model, &mut data, *id, rf).iter().copied().collect::<Vec<_>>()));
            }
            fr.insert(name.clone(), Value::Object(e));
        }
        o.insert("frames".into(), Value::Object(fr));
        o.insert("M".into(), mat(crba(&model, &mut data, &q)));
        let c = coriolis_matrix(&model, &mut data, &q, &v).clone();
        o.insert("C".into(), mat(&c));
        o.insert("Cv".into(), vecj(&(&c * nalgebra::DVector::from_column_slice(&v))));
        o.insert("g".into(), vecj(gravity(&model, &mut data, &q)));
        o.insert("rnea".into(), vecj(rnea(&model, &mut data, &q, &v, &a)));
        o.insert("nle".into(), vecj(nonlinear_effects(&model, &mut data, &q, &v)));
        // Forward dynamics under the sample's `a` taken as joint torques.
        o.insert("fd".into(), vecj(forward_dynamics(&model, &mut data, &q, &v, &a)?));
        compute_all_terms(&model, &mut data, &q, &v);
        o.insert("all_M".into(), mat(&data.m));
        o.insert("all_C".into(), mat(&data.c));
        o.insert("all_g".into(), vecj(&data.g));
        o.insert("all_nle".into(), vecj(&data.nle));
        out.push(Value::Object(o));
    }
    let joints: Vec<&str> = model.joints.iter().skip(1).map(|j| j.name.as_str()).collect();
    println!("{}", json!({"joints": joints, "results": out}));
    Ok(())
}
