//! Malformed scene files: each error names the file, the key and what was expected.

use edan_sim::scene::Scene;
use edan_sim::world::SimWorld;

fn err(text: &str) -> String {
    match Scene::parse(text, "bad.toml") {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn has(e: &str, words: &[&str]) {
    for w in words {
        assert!(e.contains(w), "error '{e}' should mention '{w}'");
    }
}

#[test]
fn the_packaged_scenes_load() {
    for name in ["door.toml", "open_floor.toml"] {
        let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../assets/scenes").join(name);
        Scene::load(&p).unwrap_or_else(|e| panic!("{name}: {e}"));
    }
}

#[test]
fn unknown_keys_wrong_types_and_bad_values_are_named() {
    has(&err("[sim]\ndt = 0.001\nsped = 3\n"), &["bad.toml", "sped"]);
    has(&err("[sim]\ndt = \"fast\"\n"), &["bad.toml", "dt"]);
    has(&err("[sim]\ndt = 0.5\n"), &["bad.toml", "sim.dt", "0.5"]);
    has(&err("[sim]\ndt = nan\n"), &["sim.dt"]);
    has(&err("[robot]\narm_q = [0.0, 1.0]\n"), &["bad.toml", "arm_q"]);
    has(&err("[robot]\ntorque_noise_std = -1.0\n"), &["robot.torque_noise_std", "-1"]);
    has(&err("[tyres]\nrolling_radius_scale = 2.0\n"), &["tyres.rolling_radius_scale"]);
    has(&err("[power_module.input_map]\ndeadband = 0.9\n"), &["power_module.input_map.deadband"]);
    has(&err("[analog_port]\nreference_volts = 6.0\nswing_volts = 1.2\nfault_volts = 1.0\n"), &["analog_port", "fault_volts"]);
    has(&err("[encoders]\ncounts_per_rev = 4096\nsign = [1, 2]\n"), &["encoders.sign[1]"]);
    has(&err("[[walls]]\ncenter = [0.0, 0.0, 1.0]\nsize = [1.0, -1.0, 1.0]\n"), &["walls[0].size[1]"]);
    has(&err("[camera]\nwidth = 100000\n"), &["camera.width"]);
    has(&err("[camera]\nmin_range = 5.0\nmax_range = 3.0\n"), &["camera.min_range"]);
    has(&err("[grasp]\nopen_time = -0.3\n"), &["bad.toml", "grasp.open_time", "-0.3"]);
    has(&err("[grasp]\nopen_time = nan\n"), &["grasp.open_time"]);
    Scene::parse("[grasp]\nopen_time = 0.0\n", "ok.toml").unwrap(); // 0: the fingers let go at once
    let door = "[door]\nhinge = [3.0, 0.5]\nalong = [0.0, -1.0]\nopening_sign = 1.0\nwidth = 0.95\nheight = 2.0\nthickness = 0.04\nmass = 30.0\nmax_angle = 1.7\nhinge_friction = 1.0\ncloser_torque = 0.0\nhandle_height = 0.95\nhandle_inset = 0.07\nhandle_length = 0.13\nhandle_travel_deg = 45.0\nlatch_release_deg = 30.0\nhandle_spring = 1.0\n";
    Scene::parse(door, "ok.toml").unwrap();
    has(&err(&door.replace("latch_release_deg = 30.0", "latch_release_deg = 50.0")), &["door.latch_release_deg", "handle_travel_deg"]);
    has(&err(&door.replace("mass = 30.0", "mass = 0.0")), &["door.mass"]);
    has(&err(&format!("{door}handle_mass = -1.0\n")), &["door.handle_mass"]);
    has(&err(&door.replace("opening_sign = 1.0", "opening_sign = 0.5")), &["door.opening_sign"]);
    has(&err(&door.replace("handle_spring = 1.0\n", "")), &["bad.toml", "handle_spring"]);
    has(&err("not = [toml"), &["bad.toml"]);
}

#[test]
fn missing_files_name_the_path() {
    let e = Scene::load("/nope/scene.toml").unwrap_err().to_string();
    has(&e, &["/nope/scene.toml"]);
    let mut s = Scene::parse("[robot]\nurdf = \"missing.urdf\"\n", "x.toml").unwrap();
    s.dir = std::path::PathBuf::from("/tmp");
    let e = SimWorld::new(s).err().expect("missing URDF").to_string();
    has(&e, &["missing.urdf"]);
}

#[test]
fn an_arm_link_of_unsupported_geometry_is_named() {
    // A URDF whose upper arm is a cylinder: the ground truth's arm–user distance takes
    // capsules, boxes and spheres only, and the world says which body it cannot measure.
    let urdf = std::fs::read_to_string(edan_model::edan::default_urdf_path().unwrap()).unwrap();
    let i = urdf.find("<link name=\"arm_link_2\">").unwrap();
    let j = i + urdf[i..].find("<capsule radius=\"0.06\" length=\"0.08\"/>").unwrap();
    let bad = format!(
        "{}<cylinder radius=\"0.06\" length=\"0.2\"/>{}",
        &urdf[..j],
        &urdf[j + "<capsule radius=\"0.06\" length=\"0.08\"/>".len()..]
    );
    let dir = std::env::temp_dir().join(format!("edan-cyl-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("cyl.urdf"), bad).unwrap();
    let mut s = Scene::parse("[robot]\nurdf = \"cyl.urdf\"\n", "x.toml").unwrap();
    s.dir = dir.clone();
    let e = SimWorld::new(s).err().expect("a cylinder on the arm").to_string();
    has(&e, &["arm_joint_2", "capsules, boxes or spheres"]);
    std::fs::remove_dir_all(&dir).ok();
}
