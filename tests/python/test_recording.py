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
