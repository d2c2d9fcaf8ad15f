//! assets/edan.toml loads; every kind of bad value is refused with the file and the key.

use edan_runtime::config::{EdanConfig, default_config_path};

fn text() -> String {
    std::fs::read_to_string(default_config_path().unwrap()).unwrap()
}

fn err(t: &str) -> String {
    EdanConfig::parse(t, "edan.toml").unwrap_err().to_string()
}

#[test]
fn the_packaged_configuration_loads() {
    let c = EdanConfig::load(default_config_path().unwrap()).unwrap();
    assert_eq!(c.daemon.period_ns, 1_000_000);
    assert_eq!(c.daemon.namespace, "edan");
    assert!(c.urdf_path().exists(), "{}", c.urdf_path().display());
    assert!(c.backend_table("sim").is_some_and(|t| t.contains_key("scene")), "the simulator's settings are its own table");
    assert_eq!(c.control.boundaries.r_x, 0.8);
}

#[test]
fn bad_values_name_the_file_and_key() {
    let t = text();
    for (from, to, expect) in [
        ("period_ns = 1000000", "period_ns = 5", "daemon.period_ns = 5"),
        ("namespace = \"edan\"", "namespace = \"a/b\"", "daemon.namespace"),
        ("deadman_ms = 200", "deadman_ms = 0", "daemon.deadman_ms"),
        ("priority = 80", "priority = 200", "daemon.realtime.priority"),
        ("viz_rate_hz = 20.0", "viz_rate_hz = nan", "daemon.viz_rate_hz"),
        ("record_queue = 8192", "record_queue = 1", "daemon.record_queue"),
        ("deadman_ms = 200", "deadman_ms = 200\ndeadmen_ms = 3", "deadmen_ms"),
        ("deadman_ms = 200", "deadman_ms = \"long\"", "deadman_ms"),
        ("k_rot = 60.0", "k_rot = 0.0", "control.impedance.k_rot"),
        ("k_posture = 10.0", "k_posture = -1.0", "control.impedance.k_posture"),
        ("posture_rate = 0.2", "posture_rate = 0.0", "control.impedance.posture_rate"),
        ("trim_share = 0.05", "trim_share = 0.5", "control.impedance.trim_share"),
        ("deadband = 0.08 ", "deadband = 0.7 ", "hardware.chair_map"),
        ("swing_volts = 1.2 ", "swing_volts = 4.0 ", "hardware.analog_port"),
        ("counts_per_rev = 4096", "counts_per_rev = 0", "hardware.encoders"),
        ("urdf = \"edan.urdf\"", "urdf = \"\"", "hardware.urdf"),
        ("[hardware.chair_map]", "[hardware.chair_mapp]", "chair_mapp"),
    ] {
        assert!(t.contains(from), "{from}");
        let e = err(&t.replace(from, to));
        assert!(e.starts_with("edan.toml: ") && e.contains(expect), "{to}: {e}");
    }
    let e = err(&t.replace("[daemon.realtime]", "[daemon.rt]"));
    assert!(e.contains("rt") || e.contains("realtime"), "{e}");
    // The old key says where it went.
    let e = err(&t.replace("[daemon]\n", "[daemon]\nscene = \"scenes/door.toml\"\n"));
    assert!(e.contains("backend.sim"), "{e}");
    // A missing URDF names the key and the file.
    let mut c = EdanConfig::parse(&t.replace("urdf = \"edan.urdf\"", "urdf = \"nope.urdf\""), "edan.toml").unwrap();
    c.path = "edan.toml".into();
    let e = c.read_urdf().unwrap_err().to_string();
    assert!(e.contains("hardware.urdf") && e.contains("nope.urdf"), "{e}");
    let e = EdanConfig::load("/nonexistent/edan.toml").unwrap_err().to_string();
    assert!(e.contains("/nonexistent/edan.toml"), "{e}");
}
