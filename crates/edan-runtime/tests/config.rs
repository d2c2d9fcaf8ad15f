//! assets/edan.toml loads; every kind of bad value is refused with the file and the key.

use edan_runtime::config::{EdanConfig, default_config_path};

fn text() -> String {
    std::fs::read_to_string(default_config_path()).unwrap()
}

fn err(t: &str) -> String {
    EdanConfig::parse(t, "edan.toml").unwrap_err().to_string()
}

#[test]
fn the_packaged_configuration_loads() {
    let c = EdanConfig::load(default_config_path()).unwrap();
    assert_eq!(c.daemon.period_ns, 1_000_000);
    assert_eq!(c.daemon.namespace, "edan");
    assert!(c.scene_path().exists(), "{}", c.scene_path().display());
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
    ] {
        assert!(t.contains(from), "{from}");
        let e = err(&t.replace(from, to));
        assert!(e.starts_with("edan.toml: ") && e.contains(expect), "{to}: {e}");
    }
    let e = err(&t.replace("[daemon.realtime]", "[daemon.rt]"));
    assert!(e.contains("rt") || e.contains("realtime"), "{e}");
    let e = EdanConfig::load("/nonexistent/edan.toml").unwrap_err().to_string();
    assert!(e.contains("/nonexistent/edan.toml"), "{e}");
}
