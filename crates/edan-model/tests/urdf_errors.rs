//! Malformed and inconsistent URDFs: each gives one clear error naming the element, and
//! none panics.

use edan_model::{LoadOptions, Model, ModelError, edan};

const LINK_OK: &str = r#"<inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial>"#;

fn robot(body: &str) -> String {
    format!(r#"<?xml version="1.0"?><robot name="t">{body}</robot>"#)
}

fn two_links(joint: &str) -> String {
    robot(&format!(r#"<link name="a">{LINK_OK}</link><link name="b">{LINK_OK}</link>{joint}"#))
}

fn err(text: &str) -> String {
    match Model::from_urdf_str(text) {
        Ok(_) => panic!("expected an error for:\n{text}"),
        Err(e) => e.to_string(),
    }
}

fn assert_mentions(e: &str, words: &[&str]) {
    for w in words {
        assert!(e.contains(w), "error '{e}' should mention '{w}'");
    }
}

#[test]
fn the_packaged_urdf_loads_in_both_forms() {
    let arm = Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::arm_options()).unwrap();
    assert_eq!(arm.nv(), 8);
    let wb = Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &edan::whole_body_options()).unwrap();
    assert_eq!(wb.nv(), 17);
    let full = Model::from_urdf_file(edan::default_urdf_path().unwrap()).unwrap();
    assert_eq!(full.nv(), 14);
    // 190 kg chair + 75 kg user + 30 kg arm and electronics.
    assert!((full.total_mass() - 295.0).abs() < 0.01, "{}", full.total_mass());
    for name in [edan::FRAME_EE, edan::FRAME_ELBOW, edan::FRAME_CAMERA, edan::FRAME_USER, edan::FRAME_ARM_BASE] {
        arm.frame_id(name).unwrap();
    }
}

#[test]
fn missing_file_names_the_path() {
    let e = Model::from_urdf_file("/nonexistent/edan.urdf").unwrap_err().to_string();
    assert_mentions(&e, &["/nonexistent/edan.urdf"]);
}

#[test]
fn not_xml_or_not_urdf_is_a_parse_error() {
    for text in ["", "not xml at all", "<robot name='x'><link name='a'>", "<robot><joint name='j' type='fixed'/></robot>"] {
        let e = Model::from_urdf_str(text).unwrap_err();
        assert!(matches!(e, ModelError::Parse(_) | ModelError::Tree(_)), "{text}: {e}");
    }
}

#[test]
fn deep_nesting_is_refused_before_parsing() {
    let deep = format!("<robot name='x'>{}{}</robot>", "<a>".repeat(10_000), "</a>".repeat(10_000));
    assert_mentions(&err(&deep), &["nested"]);
}

#[test]
fn joint_naming_a_missing_link() {
    let j = r#"<joint name="j1" type="revolute"><parent link="a"/><child link="zz"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#;
    assert_mentions(&err(&two_links(j)), &["j1", "child link 'zz' does not exist"]);
    let j = r#"<joint name="j1" type="revolute"><parent link="nope"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#;
    assert_mentions(&err(&two_links(j)), &["j1", "parent link 'nope'"]);
}

#[test]
fn two_roots_and_cycles() {
    assert_mentions(&err(&two_links("")), &["2 root links", "a", "b"]);
    let cyc = robot(&format!(
        r#"<link name="r">{LINK_OK}</link><link name="a">{LINK_OK}</link><link name="b">{LINK_OK}</link>
        <joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>
        <joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint>"#
    ));
    assert_mentions(&err(&cyc), &["not connected to the root"]);
    let two_parents = robot(&format!(
        r#"<link name="r">{LINK_OK}</link><link name="a">{LINK_OK}</link>
        <joint name="j1" type="fixed"><parent link="r"/><child link="a"/></joint>
        <joint name="j2" type="fixed"><parent link="r"/><child link="a"/></joint>"#
    ));
    assert_mentions(&err(&two_parents), &["j2", "already has parent joint 'j1'"]);
}

#[test]
fn physically_impossible_links() {
    let bad_mass =
        robot(r#"<link name="a"><inertial><mass value="-2"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#);
    assert_mentions(&err(&bad_mass), &["link 'a'", "positive mass"]);
    let nan = robot(
        r#"<link name="a"><inertial><mass value="NaN"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#,
    );
    assert_mentions(&err(&nan), &["link 'a'", "finite"]);
    let not_pd =
        robot(r#"<link name="a"><inertial><mass value="1"/><inertia ixx="1" ixy="2" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#);
    assert_mentions(&err(&not_pd), &["link 'a'", "positive definite"]);
    let triangle = robot(
        r#"<link name="a"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="1"/></inertial></link>"#,
    );
    assert_mentions(&err(&triangle), &["link 'a'", "triangle inequality"]);
    let massless_with_inertia =
        robot(r#"<link name="a"><inertial><mass value="0"/><inertia ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="1"/></inertial></link>"#);
    assert_mentions(&err(&massless_with_inertia), &["link 'a'", "mass is 0"]);
}

#[test]
fn bad_joints() {
    let zero_axis = r#"<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#;
    assert_mentions(&err(&two_links(zero_axis)), &["j1", "axis is zero"]);
    let limits = r#"<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="1" upper="-1" effort="1" velocity="1"/></joint>"#;
    assert_mentions(&err(&two_links(limits)), &["j1", "lower 1 > upper -1"]);
    let floating = r#"<joint name="j1" type="floating"><parent link="a"/><child link="b"/></joint>"#;
    assert_mentions(&err(&two_links(floating)), &["j1", "not supported"]);
    let nan_origin = r#"<joint name="j1" type="fixed"><parent link="a"/><child link="b"/><origin xyz="0 NaN 0"/></joint>"#;
    assert_mentions(&err(&two_links(nan_origin)), &["j1", "non-finite"]);
    let neg_vel = r#"<joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="-3"/></joint>"#;
    assert_mentions(&err(&two_links(neg_vel)), &["j1", "velocity limit"]);
    let dup = format!(
        "{}{}",
        r#"<joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>"#,
        r#"<joint name="j1" type="fixed"><parent link="a"/><child link="b"/></joint>"#
    );
    assert_mentions(&err(&two_links(&dup)), &["j1", "defined twice"]);
    let self_loop = r#"<joint name="j1" type="fixed"><parent link="a"/><child link="a"/></joint>"#;
    assert_mentions(&err(&two_links(self_loop)), &["j1", "same link"]);
}

#[test]
fn a_joint_that_moves_no_mass_is_refused() {
    let t = robot(&format!(
        r#"<link name="a">{LINK_OK}</link><link name="b"/>
        <joint name="j1" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#
    ));
    assert_mentions(&err(&t), &["j1", "moves no mass"]);
}

#[test]
fn locking_unknown_or_fixed_joints_is_an_error() {
    let opts = LoadOptions { lock_joints: vec!["no_such_joint".into()], ..Default::default() };
    let e = Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &opts).unwrap_err().to_string();
    assert_mentions(&e, &["no_such_joint"]);
    let opts = LoadOptions { lock_joints: vec!["tcp_joint".into()], ..Default::default() };
    let e = Model::from_urdf_file_with(edan::default_urdf_path().unwrap(), &opts).unwrap_err().to_string();
    assert_mentions(&e, &["tcp_joint", "already fixed"]);
}

#[test]
fn unknown_frame_names_the_model() {
    let m = Model::from_urdf_file(edan::default_urdf_path().unwrap()).unwrap();
    assert_mentions(&m.frame_id("nope").unwrap_err().to_string(), &["frame", "nope", "edan"]);
}

#[test]
fn truncated_and_mangled_versions_of_the_real_urdf_never_panic() {
    let text = std::fs::read_to_string(edan::default_urdf_path().unwrap()).unwrap();
    let bytes = text.as_bytes();
    // Truncations at many points, and single-byte corruptions.
    for cut in (0..bytes.len()).step_by(97) {
        let s = String::from_utf8_lossy(&bytes[..cut]);
        let _ = Model::from_urdf_str(&s);
    }
    let mut seed = 12345u64;
    for _ in 0..300 {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        let pos = (seed >> 33) as usize % bytes.len();
        let mut b = bytes.to_vec();
        b[pos] = b"<>/\"= 0-9en."[(seed >> 20) as usize % 12];
        let _ = Model::from_urdf_str(&String::from_utf8_lossy(&b));
    }
}
