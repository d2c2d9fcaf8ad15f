"""The live view: `edan daemon --foxglove` serves Foxglove's WebSocket protocol (`foxglove.sdk.v1`) from the
recorder's side. A client written here from the protocol (the `websockets` package, nothing
of edan's) connects, reads the advertised channels, subscribes and decodes robot state (CDR,
with mcap_ros2's decoder built from the advertised schema), transforms (JSON) and a depth
image (sensor_msgs/msg/Image); the daemon's loop statistics with the client attached are
those of a run without one (no deadline missed, nothing dropped from the recording)."""
import json
import os
import pathlib
import re
import struct
import subprocess
import time

import pytest
from mcap_ros2._dynamic import generate_dynamic
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from conftest import edan_binary


def _start(tmp_path, ns, *extra):
    env = dict(os.environ, EDAN_RUNTIME_DIR=str(tmp_path / "run"))
    d = subprocess.Popen([edan_binary(), "daemon", "--namespace", ns, *extra], stderr=subprocess.PIPE, text=True, env=env)
    addr = None
    t0 = time.time()
    lines = []
    while time.time() - t0 < 30:
        line = d.stderr.readline()
        if not line:
            break
        lines.append(line)
        m = re.search(r"live view on ws://(\S+)", line)
        if m:
            addr = m.group(1)
            break
    if addr is None:
        d.kill()
        pytest.fail("the daemon printed no live view address: " + "".join(lines))
    return d, addr, env


def _status(ns, env):
    out = subprocess.run([edan_binary(), "status", "--namespace", ns, "--json"], capture_output=True, text=True, env=env)
    return json.loads(out.stdout) if out.returncode == 0 else None


def test_a_live_client_receives_state_transforms_and_depth(tmp_path):
    ns = f"live{os.getpid()}"
    rec = tmp_path / "live.mcap"
    d, addr, env = _start(tmp_path, ns, "--foxglove", "127.0.0.1:0", "--record", str(rec), "--max-ticks", "20000")
    try:
        got = {}
        with connect(f"ws://{addr}", subprotocols=["foxglove.sdk.v1"], open_timeout=10) as ws:
            channels, info = {}, None
            want = {"/state", "/sensor", "/command", "/tf", "/scene", "/depth", "/depth/camera_info", "/door"}
            t0 = time.time()
            while time.time() - t0 < 10 and not want <= {c["topic"] for c in channels.values()}:
                m = ws.recv(timeout=5)
                if isinstance(m, str):
                    msg = json.loads(m)
                    if msg["op"] == "serverInfo":
                        info = msg
                    elif msg["op"] == "advertise":
                        for c in msg["channels"]:
                            channels[c["id"]] = c
            assert info is not None and info["name"].startswith("edan")
            by_topic = {c["topic"]: c for c in channels.values()}
            for t in sorted(want):
                assert t in by_topic, f"{t} advertised: {sorted(by_topic)}"
            assert by_topic["/state"]["encoding"] == "cdr" and by_topic["/state"]["schemaEncoding"] == "ros2msg"
            assert by_topic["/depth"]["schemaName"] == "sensor_msgs/msg/Image"
            subs = {i: by_topic[t] for i, t in enumerate(["/state", "/tf", "/depth"])}
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i, "channelId": c["id"]} for i, c in subs.items()]}))
            decoders = {i: generate_dynamic(c["schemaName"], c["schema"])[c["schemaName"]] for i, c in subs.items() if c["encoding"] == "cdr"}
            t0 = time.time()
            # Until each channel has arrived and half a second of the run has streamed.
            while time.time() - t0 < 20 and not ({"/state", "/tf", "/depth"} <= set(got) and got["/state"][-1][1].tick >= 500):
                m = ws.recv(timeout=10)
                if isinstance(m, bytes) and m[0] == 0x01:  # messageData
                    sub, log_time = struct.unpack_from("<IQ", m, 1)
                    payload = m[13:]
                    topic = subs[sub]["topic"]
                    got.setdefault(topic, []).append((log_time, json.loads(payload) if topic == "/tf" else decoders[sub](payload)))
        state = got["/state"][-1][1]
        assert len(state.eta) == 2 and state.tick >= 500 and state.mode == 0, "robot state decoded (hold mode)"
        ticks = [s.tick for _, s in got["/state"]]
        assert ticks == sorted(ticks) and len(set(ticks)) == len(ticks), "in order, none twice"
        # Stamps are the simulated clock (ns), the state's tick at 1 kHz.
        assert got["/state"][-1][0] == state.tick * 1_000_000
        tf = got["/tf"][-1][1]
        assert {t["child_frame_id"] for t in tf["transforms"]} >= {"odom", "base_link", "tcp"}
        img = got["/depth"][-1][1]
        assert img.encoding == "32FC1" and len(img.data) == 4 * img.width * img.height and img.header.frame_id == "camera_optical"
        s = _status(ns, env)
        assert s is not None and s["loop"]["record_drops"] == 0, s
    finally:
        subprocess.run([edan_binary(), "shutdown", "--namespace", ns], capture_output=True, env=env)
        try:
            d.wait(timeout=30)
        except subprocess.TimeoutExpired:
            d.kill()
    assert d.returncode == 0, d.stderr.read()
    # The recording made beside the live view is whole.
    rep = json.loads(subprocess.run([edan_binary(), "report", str(rec), "--json"], capture_output=True, text=True).stdout)
    assert rep["finished"] and rep["channels"]["/state"] >= 500


def test_a_scenario_run_is_watched_live_in_ros2_form_at_its_pace(tmp_path):
    """`edan sim run --foxglove --ros2 --pace 4`: the live view of a scenario run serves the
    ROS 2 form of the channels (`/tf` as tf2_msgs/msg/TFMessage, CDR), decoded from the
    advertised schemas; the run is paced (4x real time: never faster than 12 s / 4) and
    still passes and records whole."""
    rec = tmp_path / "drive.mcap"
    p = subprocess.Popen([edan_binary(), "sim", "run", "manual_drive", "--foxglove", "127.0.0.1:0", "--ros2", "--pace", "4",
                          "--record", str(rec), "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    try:
        addr = None
        while addr is None:
            line = p.stderr.readline()
            assert line, "the run printed no live view address"
            m = re.search(r"live view on ws://(\S+)", line)
            addr = m and m.group(1)
        got = {}
        with connect(f"ws://{addr}", subprotocols=["foxglove.sdk.v1"], open_timeout=10) as ws:
            channels = {}
            while not {"/state", "/tf"} <= {c["topic"] for c in channels.values()}:
                msg = json.loads(ws.recv(timeout=10))
                if msg["op"] == "advertise":
                    channels.update({c["id"]: c for c in msg["channels"]})
            by_topic = {c["topic"]: c for c in channels.values()}
            assert by_topic["/tf"]["schemaName"] == "tf2_msgs/msg/TFMessage" and by_topic["/tf"]["encoding"] == "cdr"
            subs = {0: by_topic["/state"], 1: by_topic["/tf"]}
            ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": i, "channelId": c["id"]} for i, c in subs.items()]}))
            dec = {i: generate_dynamic(c["schemaName"], c["schema"])[c["schemaName"]] for i, c in subs.items()}
            # Watch to the end, as a viewer does: the run closes the connection when it ends.
            try:
                while True:
                    m = ws.recv(timeout=30)
                    if isinstance(m, bytes) and m[0] == 0x01:
                        sub, _ = struct.unpack_from("<IQ", m, 1)
                        got.setdefault(subs[sub]["topic"], []).append(dec[sub](m[13:]))
            except ConnectionClosed:
                pass
        assert len(got["/tf"]) >= 2 and len(got["/state"]) >= 100, {k: len(v) for k, v in got.items()}
        assert {t.child_frame_id for t in got["/tf"][-1].transforms} >= {"odom", "base_link", "tcp"}
        ticks = [s.tick for s in got["/state"]]
        assert ticks == sorted(ticks)
        out, err = p.communicate(timeout=60)
    finally:
        p.kill()
    assert p.returncode == 0, err
    run = json.loads(out)
    assert run["passed"] and run["wall_secs"] >= 12.0 / 4
    rep = json.loads(subprocess.run([edan_binary(), "report", str(rec), "--json"], capture_output=True, text=True).stdout)
    assert rep["finished"] and rep["channels"]["/state"] == 12000


def test_a_bad_live_address_is_refused_naming_it(tmp_path):
    out = subprocess.run([edan_binary(), "daemon", "--namespace", f"lbad{os.getpid()}", "--foxglove", "localhost"], capture_output=True, text=True,
                         env=dict(os.environ, EDAN_RUNTIME_DIR=str(tmp_path / "run")), timeout=30)
    assert out.returncode == 2 and "--foxglove" in out.stderr and "localhost" in out.stderr, out.stderr


def _panels(node):
    if isinstance(node, str):
        return [node]
    return _panels(node["first"]) + _panels(node["second"])


def test_the_packaged_foxglove_layout_names_what_a_recording_has(tmp_path):
    """assets/foxglove/edan.json: every panel in its tree is configured and every configured
    panel placed; every topic and message path it names exists in a door run's recording
    (the field decoded, the index inside the array)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    import edan_wbc

    layout = json.loads((pathlib.Path(__file__).resolve().parents[2] / "assets" / "foxglove" / "edan.json").read_text())
    placed = _panels(layout["layout"])
    assert sorted(placed) == sorted(layout["configById"]), "each panel placed once and configured"
    rec = tmp_path / "door.mcap"
    edan_wbc.run_scenario("door", overrides={"scenario.duration": 1.0}, record=str(rec))
    first = {}
    with open(rec, "rb") as f:
        for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/state", "/depth", "/depth/camera_info"]):
            first.setdefault(channel.topic, msg)
    paths, topics = [], set()
    for pid, cfg in layout["configById"].items():
        paths += [p["value"] for p in cfg.get("paths", [])]
        topics |= {v for k, v in cfg.get("imageMode", {}).items() if k.endswith("Topic")}
        topics |= set(cfg.get("topics", {})) - {"/depth"} if pid.startswith("3D") else set()
    for t in topics:
        assert t in first or t == "/scene", f"layout topic {t} not in the recording"
    for p in paths:
        m = re.fullmatch(r"(/[\w/]+)\.(\w+)(?:\[(\d+)\])?", p)
        assert m, f"message path {p!r}"
        topic, field, idx = m.group(1), m.group(2), m.group(3)
        msg = first[topic]
        assert hasattr(msg, field), f"{p}: {topic} has no field {field}"
        if idx is not None:
            assert int(idx) < len(getattr(msg, field)), f"{p}: index beyond the array"
