"""Recordings are self-describing: the Python `mcap` reader with `mcap_ros2`'s CDR decoder
(an implementation independent of edan's) decodes every channel of an `edan sim run`
recording from the schemas in the file, and the values agree with what `edan report`
computes from the same file."""
import json
import math
import subprocess

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from conftest import ROOT, edan_binary


def test_every_channel_decodes_with_the_python_readers(tmp_path):
    rec = tmp_path / "run.mcap"
    edan = edan_binary()
    out = subprocess.run([edan, "sim", "run", str(ROOT / "assets/scenarios/following.toml"), "--record", str(rec), "--json"],
                         capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    run = json.loads(out.stdout)
    assert run["passed"] and run["ticks"] == 9000

    topics = {}
    states = []
    truth = []
    with open(rec, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
        cdr = ["/sensor", "/input", "/events", "/command", "/state", "/ground_truth", "/loop"]
        for schema, channel, message, msg in reader.iter_decoded_messages(topics=cdr):
            assert schema.encoding == "ros2msg" and channel.message_encoding == "cdr"
            topics[channel.topic] = topics.get(channel.topic, 0) + 1
            if channel.topic == "/state":
                states.append(msg)
            elif channel.topic == "/ground_truth":
                truth.append(msg)
        f.seek(0)
        for schema, channel, message in make_reader(f).iter_messages(topics=["/tf"]):
            assert schema.name == "foxglove.FrameTransforms" and schema.encoding == "jsonschema"
            tf = json.loads(message.data)
            assert tf["transforms"][0]["child_frame_id"] == "base_link"
            topics["/tf"] = topics.get("/tf", 0) + 1
        f.seek(0)
        for schema, channel, message in make_reader(f).iter_messages(topics=["/scene"]):
            assert schema.name == "foxglove.SceneUpdate" and schema.encoding == "jsonschema"
            scene = json.loads(message.data)
            robot = next(e for e in scene["entities"] if e["id"] == "robot")
            # The URDF's visual primitives: chassis, wheels, casters, arm links, hand.
            assert len(robot["cubes"]) + len(robot["cylinders"]) >= 10
            topics["/scene"] = topics.get("/scene", 0) + 1
    assert meta["edan"]["clock"] == "lockstep" and "[control.velocity]" in meta["edan"]["config_toml"]
    for t in ["/sensor", "/input", "/command", "/state", "/ground_truth"]:
        assert topics[t] == 9000, (t, topics[t])
    assert topics["/events"] == 1 and topics["/loop"] == 90 and topics["/tf"] == 180 and topics["/scene"] == 180
    # Stamps are the tick counter, in order; the mode switch to following (code 4) is visible.
    assert [s.tick for s in states[:3]] == [0, 1, 2] and states[-1].tick == 8999
    assert states[-1].mode == 4 and states[-1].fault == 0
    # Ground-truth travel from the Python-decoded values equals edan's own metric.
    travel = math.hypot(truth[-1].chair[0] - truth[0].chair[0], truth[-1].chair[1] - truth[0].chair[1])
    assert abs(travel - run["metrics"]["chair_travel_m"]) < 1e-12
    # The peak platform force, from /state decoded in Python, equals edan report's.
    rep = json.loads(subprocess.run([edan, "report", str(rec), "--json"], capture_output=True, text=True, check=True).stdout)
    peak = max(abs(s.tau_b[0]) for s in states)
    assert abs(peak - rep["metrics"]["peak_platform_force_n"]) < 1e-12
    assert rep["finished"] and rep["channels"]["/command"] == 9000


def test_a_cut_recording_reads_in_python_up_to_its_last_complete_chunk(tmp_path):
    """What a daemon killed mid-run leaves: the Python stream reader gets every message of
    the complete chunks before the cut, then stops at the damaged record."""
    from mcap.records import Channel, Message
    from mcap.stream_reader import StreamReader

    rec = tmp_path / "run.mcap"
    edan = edan_binary()
    subprocess.run([edan, "sim", "run", str(ROOT / "assets/scenarios/following.toml"), "--record", str(rec)],
                   capture_output=True, text=True, check=True, cwd=tmp_path)
    data = rec.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 6 // 10])
    channels, ticks, stopped = {}, [], None
    try:
        for r in StreamReader(open(cut, "rb")).records:
            if isinstance(r, Channel):
                channels[r.id] = r.topic
            elif isinstance(r, Message) and channels.get(r.channel_id) == "/state":
                ticks.append(r.log_time // 1_000_000)
    except Exception as e:  # the damaged last chunk
        stopped = e
    assert stopped is not None
    assert 3000 < len(ticks) < 9000, len(ticks)
    assert ticks == list(range(len(ticks))), "every tick up to the cut, in order"


def _quat_to_matrix(q):
    import numpy as np
    x, y, z, w = q["x"], q["y"], q["z"], q["w"]
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ])


def test_one_frame_tree_and_depth_images_a_ros_reader_decodes(tmp_path):
    """Every frame any channel names joins one tree rooted at `world` (each child has one
    parent); `/depth` is a standard `sensor_msgs/msg/Image` (32FC1) with its
    `sensor_msgs/msg/CameraInfo`, decoded by mcap_ros2 from the file's own schemas. The
    oracle: the pixels, back-projected through the CameraInfo's K and the recorded tree
    world → odom → base_link → camera_optical at the start, land on the faces of the walls and
    the closed leaf the recording's scene describes (the camera sees the door wall from
    1.85 m)."""
    import tomllib
    import numpy as np
    import edan_wbc

    rec = tmp_path / "door.mcap"
    edan_wbc.run_scenario("door", overrides={"scenario.duration": 1.0}, record=str(rec))
    parent, frames = {}, set()
    first_tf, images, infos = None, [], []
    with open(rec, "rb") as f:
        scene = tomllib.loads({m.name: m.metadata for m in make_reader(f).iter_metadata()}["edan"]["scene_toml"])
        f.seek(0)
        for schema, channel, message in make_reader(f).iter_messages(topics=["/tf", "/scene"]):
            doc = json.loads(message.data)
            if channel.topic == "/tf":
                for t in doc["transforms"]:
                    child, par = t["child_frame_id"], t["parent_frame_id"]
                    assert parent.setdefault(child, par) == par, f"{child} has two parents"
                    frames |= {child, par}
                if first_tf is None and any(t["child_frame_id"] == "camera_optical" for t in doc["transforms"]):
                    first_tf = {t["child_frame_id"]: t for t in doc["transforms"]}
            else:
                frames |= {e["frame_id"] for e in doc["entities"]}
        f.seek(0)
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, msg in reader.iter_decoded_messages(topics=["/depth", "/depth/camera_info"]):
            frames.add(msg.header.frame_id)
            if channel.topic == "/depth":
                assert schema.name == "sensor_msgs/msg/Image"
                images.append(msg)
            else:
                assert schema.name == "sensor_msgs/msg/CameraInfo"
                infos.append(msg)
    for fr in frames:
        seen, p = {fr}, fr
        while p in parent:
            p = parent[p]
            assert p not in seen, f"a cycle through {p}"
            seen.add(p)
        assert p == "world", f"{fr} does not join the tree at world (its root is {p})"
    assert {"world", "odom", "base_link", "camera_optical", "base_link_true"} <= frames
    assert len(images) == len(infos) >= 1, "the images perception was given"
    img, info = images[0], infos[0]
    assert img.encoding == "32FC1" and img.is_bigendian == 0 and img.step == 4 * img.width
    assert (info.height, info.width) == (img.height, img.width) and (info.header.stamp.sec, info.header.stamp.nanosec) == (img.header.stamp.sec, img.header.stamp.nanosec)
    depth = np.frombuffer(bytes(img.data), dtype="<f4").reshape(img.height, img.width)
    k = np.array(info.k).reshape(3, 3)
    assert k[2, 2] == 1.0 and k[0, 1] == 0.0 and list(info.d) == [0.0] * 5
    # Back-project: pixel (u, v) with depth z along the optical axis is z·K⁻¹(u, v, 1).
    v, u = np.nonzero(depth > 0)
    z = depth[v, u].astype(float)
    pts = np.linalg.solve(k, np.vstack([u, v, np.ones_like(u)]).astype(float)) * z
    # The first /tf that places the camera: odometry is still the start pose's (zero) there.
    def chain(*names):
        r, p = np.eye(3), np.zeros(3)
        for n in names:
            t = first_tf[n]
            rn, pn = _quat_to_matrix(t["rotation"]), np.array([t["translation"][a] for a in "xyz"])
            r, p = r @ rn, r @ pn + p
        return r, p
    r, p = chain("odom", "base_link", "camera_optical")
    world = (r @ pts).T + p
    # The door wall of this scene is normal to x: the walls' and the closed leaf's faces.
    faces = [w["center"][0] - 0.5 * w["size"][0] for w in scene["walls"]]
    faces.append(scene["door"]["hinge"][0] - 0.5 * scene["door"]["thickness"])
    off = np.min(np.abs(world[:, :1] - np.array(faces)[None, :]), axis=1)
    assert (off < 0.02).mean() > 0.95, f"{(off < 0.02).mean():.3f} of the pixels within 2 cm of a face at x = {faces}"
    assert np.ptp(world[:, 1]) > 1.5 and np.ptp(world[:, 2]) > 1.0, "the image spans the wall"


def _strict(schema):
    """The schema with no field beyond those it names (a misspelt or extra field fails)."""
    if isinstance(schema, dict):
        out = {k: _strict(v) for k, v in schema.items()}
        if out.get("type") == "object":
            out["additionalProperties"] = False
        return out
    if isinstance(schema, list):
        return [_strict(v) for v in schema]
    return schema


def _untyped(schema, path="$"):
    """Where a schema leaves a value's fields or items untyped."""
    bad = []
    if isinstance(schema, dict):
        if schema.get("type") == "object" and not schema.get("properties"):
            bad.append(path)
        if schema.get("type") == "array" and "items" not in schema:
            bad.append(path)
        for k, v in schema.get("properties", {}).items():
            bad += _untyped(v, f"{path}.{k}")
        if "items" in schema:
            bad += _untyped(schema["items"], f"{path}[]")
    return bad


def test_the_foxglove_channels_carry_full_schemas_their_messages_follow(tmp_path):
    """/tf and /scene embed schemas that type every field (no bare "object" or "array"), and
    every message of a run follows them with no field they do not name."""
    import jsonschema

    rec = tmp_path / "run.mcap"
    out = subprocess.run([edan_binary(), "sim", "run", "whole_body_reach", "--record", str(rec)], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    validators, n = {}, {}
    with open(rec, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(topics=["/tf", "/scene"]):
            if channel.topic not in validators:
                s = json.loads(schema.data)
                assert _untyped(s) == [], f"{schema.name}: untyped {_untyped(s)}"
                jsonschema.Draft202012Validator.check_schema(s)
                validators[channel.topic] = jsonschema.Draft202012Validator(_strict(s))
            errors = list(validators[channel.topic].iter_errors(json.loads(message.data)))
            assert not errors, f"{channel.topic}: {errors[0].message} at {list(errors[0].absolute_path)}"
            n[channel.topic] = n.get(channel.topic, 0) + 1
    assert n["/tf"] > 10 and n["/scene"] > 10
