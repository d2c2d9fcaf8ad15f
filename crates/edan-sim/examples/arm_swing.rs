//! The unforced, frictionless arm on a fixed chair released from `q0`, integrated by the
//! simulator at step `dt` for `duration` s; prints the joint angles every `every` steps as
//! JSON (for the MuJoCo comparison in `tests/python/test_mujoco.py`).
//!
//! Input on stdin: `{"q0": [8 angles], "dt": 0.001, "duration": 0.3, "every": 1}`.
use edan_sim::arm_bench::ArmBench;
use serde_json::{Value, json};
use std::io::Read;

fn main() {
    let mut s = String::new();
    std::io::stdin().read_to_string(&mut s).expect("stdin");
    let v: Value = serde_json::from_str(&s).expect("json input");
    let q0: Vec<f64> = v["q0"].as_array().expect("q0").iter().map(|x| x.as_f64().expect("number")).collect();
    let dt = v["dt"].as_f64().unwrap_or(1e-3);
    let n = (v["duration"].as_f64().unwrap_or(0.3) / dt).round() as usize;
    let every = v["every"].as_u64().unwrap_or(1).max(1) as usize;
    let mut b = ArmBench::new(&q0, dt).expect("arm");
    let (mut t, mut q) = (vec![0.0], vec![b.state().0]);
    for k in 1..=n {
        b.step(&[0.0; 8]);
        if k % every == 0 {
            t.push(k as f64 * dt);
            q.push(b.state().0);
        }
    }
    println!("{}", json!({"t": t, "q": q}));
}
