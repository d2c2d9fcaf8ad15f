//! The `[control]` tables of assets/edan.toml deserialize into every law's Config, unknown
//! keys are refused, and out-of-range or inconsistent values are refused naming the key.

use edan_control::*;
use serde::Deserialize;

#[derive(Deserialize)]
struct File {
    control: ControlConfig,
}

fn load(text: &str) -> std::result::Result<ControlConfig, String> {
    let c = toml::from_str::<File>(text).map_err(|e| e.to_string())?.control;
    c.validate().map_err(|e| e.to_string())?;
    Ok(c)
}

fn text() -> String {
    std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/edan.toml")).unwrap()
}

#[test]
fn the_packaged_defaults_load_and_are_consistent() {
    let text = text();
    let d = load(&text).unwrap();
    assert_eq!(d.boundaries.r_x, 0.8, "the paper's forward boundary");
    assert!(d.safety.gamma * d.safety.eta_max[0] <= d.safety.accel_max[0], "barrier needs no more deceleration than allowed");
    assert!(d.admittance.eta_max[0] <= d.safety.eta_max[0] && d.admittance.rate_max[0] <= d.safety.accel_max[0]);
    assert!(d.following.observer_gain > 0.0 && d.following.pinv_damping > 0.0 && d.following.deadband[0] >= 0.0);
    SafetyFilter::new(d.safety).unwrap();
    // Every table builds its law.
    let v = VelocityController::new(d.velocity);
    assert!(v.gains(d.velocity.v_max).kp[0] >= v.gains(d.velocity.v_min).kp[0], "forward gains rise with speed");
    assert_eq!(ManualMode::new(d.manual).target, ManualTarget::ArmTranslation);
    assert!(Supervisor::new(d.supervisor).fault.is_none());
    assert_eq!(d.supervisor.tau_max[6], 38.0, "A6 limit as in the URDF");
}

#[test]
fn unknown_keys_wrong_types_and_bad_values_name_the_key() {
    let text = text();
    let e = load(&text.replace("r_x = 0.8", "r_x = 0.8\nrx = 1.0")).err().unwrap();
    assert!(e.contains("rx"), "{e}");
    let e = load(&text.replace("zeta = 0.8", "zeta = \"high\"")).err().unwrap();
    assert!(e.contains("zeta"), "{e}");
    let e = load(&text.replace("k_trans = 800.0", "k_trans = -800.0")).err().unwrap();
    assert!(e.contains("control.impedance.k_trans = -800"), "{e}");
    let e = load(&text.replace("gamma = 1.2", "gamma = 5.0")).err().unwrap();
    assert!(e.contains("control.safety.gamma"), "{e}");
    let e = load(&text.replace("x_min = 0.1", "x_min = nan")).err().unwrap();
    assert!(e.contains("control.boundaries.x_min = NaN"), "{e}");
    let e = load(&text.replace("v_max = 0.85", "v_max = 0.1")).err().unwrap();
    assert!(e.contains("control.velocity.v_max"), "{e}");
}
