//! assets/control.toml deserializes into every law's Config, unknown keys are refused, and
//! the defaults respect the cross-law consistency the laws document.

use edan_control::*;
use serde::Deserialize;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Following {
    observer_gain: f64,
    pinv_damping: f64,
    deadband: [f64; 2],
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Defaults {
    velocity: VelocityControlConfig,
    admittance: AdmittanceConfig,
    boundaries: BoundaryConfig,
    impedance: ImpedanceConfig,
    manual: ManualConfig,
    safety: SafetyConfig,
    supervisor: SupervisorConfig,
    following: Following,
}

fn load(text: &str) -> Result<Defaults, String> {
    toml::from_str(text).map_err(|e| e.to_string())
}

#[test]
fn the_packaged_defaults_load_and_are_consistent() {
    let text = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/control.toml")).unwrap();
    let d = load(&text).unwrap();
    assert_eq!(d.boundaries.r_x, 0.8, "the paper's forward boundary");
    assert!(d.safety.gamma * d.safety.eta_max[0] <= d.safety.accel_max[0], "barrier needs no more deceleration than allowed");
    assert!(d.admittance.eta_max[0] <= d.safety.eta_max[0] && d.admittance.rate_max[0] <= d.safety.accel_max[0]);
    assert!(d.following.observer_gain > 0.0 && d.following.pinv_damping > 0.0 && d.following.deadband[0] >= 0.0);
    SafetyFilter::new(d.safety).unwrap();
    // Every table builds its law.
    let v = VelocityController::new(d.velocity);
    assert!(v.gains(d.velocity.v_max).kp[0] >= v.gains(d.velocity.v_min).kp[0], "forward gains rise with speed");
    assert!(d.impedance.k_trans > 0.0 && d.impedance.k_rot > 0.0 && d.impedance.zeta > 0.0);
    assert_eq!(ManualMode::new(d.manual).target, ManualTarget::ArmTranslation);
    assert!(Supervisor::new(d.supervisor).fault.is_none());
    assert_eq!(d.supervisor.tau_max[6], 38.0, "A6 limit as in the URDF");
    let e = load(&text.replace("r_x = 0.8", "r_x = 0.8\nrx = 1.0")).err().unwrap();
    assert!(e.contains("rx"), "{e}");
    let e = load(&text.replace("zeta = 0.8", "zeta = \"high\"")).err().unwrap();
    assert!(e.contains("zeta"), "{e}");
}
