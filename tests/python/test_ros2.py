"""A `--ros2` recording opens in a reader that implements rosbag2's MCAP storage (the
pure-Python `rosbags`, independent of edan and of the `mcap` packages), and every message
of every channel decodes: the standard types (`tf2_msgs`, `sensor_msgs`) with rosbags' own
ROS 2 Humble definitions, the edan types with the `.msg` files of the generated `edan_msgs`
package in the repository (not the file's embedded schemas), `foxglove_msgs/SceneUpdate`
from the file's definition. The decoded values equal those of the same run recorded in the
default form (JSON `/tf` and `/scene`), and edan's own readers read the ROS 2 file."""
import json
import subprocess
from pathlib import Path

from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.interfaces import QosReliability

from conftest import ROOT, edan_binary

PACKAGE = ROOT / "ros2" / "edan_msgs"
STANDARD = {"tf2_msgs/msg/TFMessage", "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo"}


def typestore():
    """Humble's standard types plus edan_msgs from the package's .msg files."""
    ts = get_typestore(Stores.ROS2_HUMBLE)
    types = {}
    for f in sorted((PACKAGE / "msg").glob("*.msg")):
        types.update(get_types_from_msg(f.read_text(), f"edan_msgs/msg/{f.stem}"))
    ts.register(types)
    return ts


def read_all(path):
    """Every message of a rosbag2 MCAP file decoded: {topic: [message]}, {topic: msgtype}."""
    ts = typestore()
    msgs, types = {}, {}
    with Reader(Path(path)) as r:
        extra = {}
        for c in r.connections:
            types[c.topic] = c.msgtype
            assert c.ext.serialization_format == "cdr", c.topic
            qos = c.ext.offered_qos_profiles
            assert qos and qos[0].reliability == QosReliability.RELIABLE, (c.topic, qos)
            if c.msgtype.startswith("foxglove_msgs/"):
                extra.update(get_types_from_msg(c.msgdef.data, c.msgtype))
            else:
                # Standard and edan types decode with definitions that are not the file's.
                assert c.msgtype in STANDARD or c.msgtype.startswith("edan_msgs/msg/"), c.msgtype
        ts.register(extra)
        for c, _, raw in r.messages():
            msgs.setdefault(c.topic, []).append(ts.deserialize_cdr(raw, c.msgtype))
    return msgs, types


def json_channel(path, topic):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [json.loads(m.data) for _, _, m in make_reader(f).iter_messages(topics=[topic])]


def test_a_ros2_recording_opens_in_a_rosbag2_reader_with_every_message_decoded(tmp_path):
    edan = edan_binary()
    ros, plain = tmp_path / "drive_ros2.mcap", tmp_path / "drive.mcap"
    for rec, extra in [(ros, ["--ros2"]), (plain, [])]:
        out = subprocess.run([edan, "sim", "run", "manual_drive", "--record", str(rec), "--json", *extra],
                             capture_output=True, text=True, cwd=tmp_path)
        assert out.returncode == 0, out.stderr
    msgs, types = read_all(ros)
    assert types["/tf"] == "tf2_msgs/msg/TFMessage" and types["/scene"] == "foxglove_msgs/msg/SceneUpdate"
    assert types["/state"] == "edan_msgs/msg/RobotState"
    # As many messages per channel as the default form of the same run (edan report counts).
    rep = json.loads(subprocess.run([edan, "report", str(plain), "--json"], capture_output=True, text=True, check=True).stdout)
    for topic, n in rep["channels"].items():
        assert len(msgs.get(topic, [])) == n, topic
    assert len(msgs["/state"]) == 12000 and msgs["/state"][-1].tick == 11999
    # /tf: the same tree and numbers as the JSON FrameTransforms of the default recording.
    tf_json = json_channel(plain, "/tf")
    assert len(tf_json) == len(msgs["/tf"]) > 100
    for a, b in zip(msgs["/tf"], tf_json):
        assert len(a.transforms) == len(b["transforms"])
        for x, y in zip(a.transforms, b["transforms"]):
            assert (x.header.frame_id, x.child_frame_id) == (y["parent_frame_id"], y["child_frame_id"])
            assert (x.header.stamp.sec, x.header.stamp.nanosec) == (y["timestamp"]["sec"], y["timestamp"]["nsec"])
            t, q = x.transform.translation, x.transform.rotation
            assert [t.x, t.y, t.z, q.x, q.y, q.z, q.w] == [y["translation"][k] for k in "xyz"] + [y["rotation"][k] for k in "xyzw"]
    # /scene: the same entities, primitives, poses, sizes and colours as the JSON SceneUpdate.
    scene_json = json_channel(plain, "/scene")
    assert len(scene_json) == len(msgs["/scene"])
    for a, b in zip(msgs["/scene"], scene_json):
        assert [e.id for e in a.entities] == [e["id"] for e in b["entities"]]
        for x, y in zip(a.entities, b["entities"]):
            assert x.frame_id == y["frame_id"] == "world"
            for kind in ["cubes", "spheres", "cylinders"]:
                px, py_ = getattr(x, kind), y[kind]
                assert len(px) == len(py_), kind
                for p, j in zip(px, py_):
                    got = [p.pose.position.x, p.pose.position.y, p.pose.position.z, p.pose.orientation.w, p.size.x, p.size.z, p.color.a]
                    want = [j["pose"]["position"]["x"], j["pose"]["position"]["y"], j["pose"]["position"]["z"],
                            j["pose"]["orientation"]["w"], j["size"]["x"], j["size"]["z"], j["color"]["a"]]
                    assert got == want, kind
    assert sum(len(e.cubes) + len(e.cylinders) for e in msgs["/scene"][0].entities) >= 10
    # edan's own readers: replay reproduces the ROS 2 file bit for bit, read_log reads it.
    v = subprocess.run([edan, "replay", "--verify", str(ros), "--json"], capture_output=True, text=True)
    assert v.returncode == 0, v.stdout + v.stderr
    import edan_wbc

    log = edan_wbc.read_log(str(ros))
    assert len(log.to_pandas("/state")) == 12000


def test_depth_door_and_ground_truth_of_a_ros2_door_run_decode(tmp_path):
    """The door scene (images, detections) through the Python runner's `ros2=True`: the
    depth images and their calibration decode with rosbags' standard sensor_msgs, as do the
    door detections with the package's DoorDetection.msg; edan_msgs carries the same
    schemas the file embeds."""
    import edan_wbc
    import numpy as np

    rec = tmp_path / "door.mcap"
    edan_wbc.run_scenario("door", overrides={"scenario.duration": 1.5}, record=str(rec), ros2=True)
    msgs, types = read_all(rec)
    assert types["/depth"] == "sensor_msgs/msg/Image" and types["/depth/camera_info"] == "sensor_msgs/msg/CameraInfo"
    img, info = msgs["/depth"][0], msgs["/depth/camera_info"][0]
    assert img.encoding == "32FC1" and img.header.frame_id == "camera_optical" == info.header.frame_id
    z = np.frombuffer(img.data.tobytes(), dtype="<f4").reshape(img.height, img.width)
    assert img.step == 4 * img.width and (z > 0).mean() > 0.5 and z[z > 0].min() > 0.1
    assert info.k[0] > 0 and info.k[8] == 1.0 and info.width == img.width
    door = msgs["/door"][0]
    assert types["/door"] == "edan_msgs/msg/DoorDetection" and door.plane_inliers > 1000
    assert abs(np.linalg.norm(door.normal) - 1.0) < 1e-9
    assert len(msgs["/ground_truth"]) == 1500 and all(np.isfinite(m.door_angle) for m in msgs["/ground_truth"])
    # The package's definitions are the file's, type for type (comments aside).
    from mcap.reader import make_reader

    with open(rec, "rb") as f:
        summary = make_reader(f).get_summary()
    for schema in summary.schemas.values():
        if schema.name.startswith("edan_msgs/msg/"):
            text = (PACKAGE / "msg" / (schema.name.rsplit("/", 1)[1] + ".msg")).read_text()
            body = "".join(line + "\n" for line in text.splitlines() if not line.startswith("#"))
            assert body == schema.data.decode(), schema.name


def test_edan_msgs_export_writes_the_repository_package(tmp_path):
    out = subprocess.run([edan_binary(), "msgs", "--export", str(tmp_path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    written = sorted(p.relative_to(tmp_path / "edan_msgs") for p in (tmp_path / "edan_msgs").rglob("*") if p.is_file())
    packaged = sorted(p.relative_to(PACKAGE) for p in PACKAGE.rglob("*") if p.is_file())
    assert written == packaged and len(written) >= 10
    for rel in written:
        assert (tmp_path / "edan_msgs" / rel).read_text() == (PACKAGE / rel).read_text(), rel
    # The package.xml is a rosidl interface package colcon builds with ament_cmake.
    import xml.etree.ElementTree as ET

    pkg = ET.parse(PACKAGE / "package.xml").getroot()
    assert pkg.get("format") == "3" and pkg.findtext("name") == "edan_msgs"
    assert pkg.findtext("member_of_group") == "rosidl_interface_packages"
    assert pkg.find("export").findtext("build_type") == "ament_cmake"
    cmake = (PACKAGE / "CMakeLists.txt").read_text()
    for f in (PACKAGE / "msg").glob("*.msg"):
        assert f'"msg/{f.name}"' in cmake, f.name
