"""The `edan` Python module (pyo3): model values against Pinocchio on the same URDF, batch
variants equal to loops, logs decoded in Rust equal to the Python `mcap` reader's values,
a scenario run from Python equal to the same run from the CLI, parameter overrides, runs
in a process pool, and bad inputs raising clear errors."""
import json
import math
import subprocess
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pinocchio as pin
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

import edan_wbc as edan
from conftest import ROOT, URDF, edan_binary
from test_pinocchio import pin_model, to_pin, rel

SCENARIO = ROOT / "assets/scenarios/following.toml"


@pytest.fixture(scope="module")
def arm():
    return edan.Model.from_urdf()


def random_q(m, rng):
    lim = m.limits
    return np.array([rng.uniform(lo, hi) if np.isfinite(lo) and np.isfinite(hi) else rng.uniform(-np.pi, np.pi) for lo, hi in lim])


def test_model_matches_pinocchio(arm):
    pm = pin_model(str(URDF), whole_body=False)
    pd = pm.createData()
    names = arm.joint_names
    rng = np.random.default_rng(7)
    worst = 0.0
    for _ in range(50):
        q_ours = random_q(arm, rng)
        v_ours, a_ours = rng.uniform(-2, 2, arm.nv), rng.uniform(-5, 5, arm.nv)
        q, perm = to_pin(pm, names, q_ours)
        v, a = v_ours[perm], a_ours[perm]
        P = lambda mat: np.asarray(mat)[np.ix_(perm, perm)]
        pin.forwardKinematics(pm, pd, q, v)
        pin.updateFramePlacements(pm, pd)
        pin.computeJointJacobians(pm, pd, q)
        for f in ["tcp", "elbow", "arm_mount"]:
            fid = pm.getFrameId(f)
            worst = max(worst, rel(arm.frame_placement(q_ours, f), pd.oMf[fid].homogeneous))
            J = arm.frame_jacobian(q_ours, f, "local_world_aligned")[:, perm]
            worst = max(worst, rel(J, pin.getFrameJacobian(pm, pd, fid, pin.LOCAL_WORLD_ALIGNED)))
        M = np.array(pin.crba(pm, pd, q))  # Pinocchio fills the upper triangle only
        worst = max(worst, rel(P(arm.mass_matrix(q_ours)), np.triu(M) + np.triu(M, 1).T))
        worst = max(worst, rel(P(arm.coriolis(q_ours, v_ours)), pin.computeCoriolisMatrix(pm, pd, q, v)))
        worst = max(worst, rel(arm.gravity(q_ours)[perm], pin.computeGeneralizedGravity(pm, pd, q)))
        worst = max(worst, rel(arm.rnea(q_ours, v_ours, a_ours)[perm], pin.rnea(pm, pd, q, v, a)))
    assert worst < 1e-9, worst


def test_batch_variants_equal_loops(arm):
    rng = np.random.default_rng(3)
    Q = np.stack([random_q(arm, rng) for _ in range(20)])
    G = arm.gravity_batch(Q)
    M = arm.mass_matrix_batch(Q)
    X = arm.frame_placement_batch(Q, "tcp")
    assert G.shape == (20, 8) and M.shape == (20, 8, 8) and X.shape == (20, 4, 4)
    for i in range(20):
        assert np.array_equal(G[i], arm.gravity(Q[i]))
        assert np.array_equal(M[i], arm.mass_matrix(Q[i]))
        assert np.array_equal(X[i], arm.frame_placement(Q[i], "tcp"))


def test_odometry_of_a_straight_drive_and_a_turn_on_the_spot(arm):
    p = arm.platform()
    r, b = p["wheel_radius"], p["track"]
    t = np.arange(1000) * 1e-3
    xi = arm.odometry(t * 0.5 / r, t * 0.5 / r, 1e-3)  # both wheels 0.5 m/s
    assert abs(xi[-1, 0] - 0.5 * t[-1]) < 1e-12 and abs(xi[-1, 1]) < 1e-12
    xi = arm.odometry(t * 0.2 / r, -t * 0.2 / r, 1e-3)  # right forward, left back
    assert abs(xi[-1, 2] - (0.4 * t[-1] / b) * np.sign(xi[-1, 2])) < 1e-9 and abs(xi[-1, 0]) < 1e-12


def test_log_decoded_in_rust_equals_the_python_mcap_reader(tmp_path):
    rec = tmp_path / "run.mcap"
    out = subprocess.run([edan_binary(), "sim", "run", str(SCENARIO), "--record", str(rec), "--json"], capture_output=True, text=True, cwd=tmp_path)
    assert out.returncode == 0, out.stderr
    log = edan.read_log(rec)
    assert log.truncated is None and log.metadata["finished"] and log.metadata["clock"] == "lockstep"
    assert set(["/sensor", "/input", "/command", "/state", "/ground_truth", "/loop"]) <= set(log.channels)
    st = log["/state"]
    assert st["eta"].shape == (9000, 2) and st["tick"].dtype == np.int64
    assert np.array_equal(st["tick"], np.arange(9000))
    # The same values through the independent reader.
    py_eta, py_q = [], []
    with open(rec, "rb") as f:
        for _, ch, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/state", "/sensor"]):
            if ch.topic == "/state":
                py_eta.append(msg.eta)
            else:
                py_q.append(msg.arm_q)
    assert np.array_equal(np.array(py_eta), st["eta"])
    assert np.array_equal(np.array(py_q), log["/sensor"]["arm_q"])
    # Field names are the ones the schemas (and `edan report`) use.
    fields = dict(edan.channel_fields()["/state"])
    assert set(fields) == set(st) and fields["tau_cmd"] == 8
    df = log.to_pandas("/state")
    assert df.shape[0] == 9000 and "eta[0]" in df.columns and abs(df.index[-1] - 8.999) < 1e-9
    with pytest.raises(KeyError, match="no channel '/nope'"):
        log["/nope"]
    # A truncated file warns and reads what it can.
    cut = tmp_path / "cut.mcap"
    data = rec.read_bytes()
    cut.write_bytes(data[: len(data) // 2])
    with pytest.warns(RuntimeWarning):
        part = edan.read_log(cut)
    assert 1000 < len(part["/state"]["tick"]) < 9000
    # A damaged file (bytes flipped in the middle of a chunk): the chunks before the damage,
    # with a warning; never a crash (RELIABILITY.md: the reader checks every chunk's CRC).
    # The middle chunk is found from the file's own chunk index (the file's middle byte may
    # fall between chunks, in records no CRC covers).
    with open(rec, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    chunk = chunks[len(chunks) // 2]
    mid = chunk.chunk_start_offset + chunk.chunk_length // 2
    bad = bytearray(data)
    for i in range(mid, mid + 64):
        bad[i] ^= 0x5A
    dmg = tmp_path / "damaged.mcap"
    dmg.write_bytes(bytes(bad))
    with pytest.warns(RuntimeWarning):
        part = edan.read_log(dmg)
    assert len(part["/state"]["tick"]) < 9000


def test_a_scenario_run_from_python_equals_the_cli_run(tmp_path):
    a, b = tmp_path / "py.mcap", tmp_path / "cli.mcap"
    res = edan.run_scenario(str(SCENARIO), seed=5, record=str(a))
    cli = json.loads(subprocess.run([edan_binary(), "sim", "run", str(SCENARIO), "--seed", "5", "--record", str(b), "--json"],
                                    capture_output=True, text=True, check=True).stdout)
    assert res["passed"] == cli["passed"] and res["ticks"] == cli["ticks"] == 9000
    for k, v in cli["metrics"].items():
        if v is None:
            assert math.isnan(res["metrics"][k])
        else:
            assert res["metrics"][k] == v, k
    la, lb = edan.read_log(a), edan.read_log(b)
    for topic in ["/sensor", "/command", "/state"]:
        for field in la[topic]:
            assert np.array_equal(la[topic][field], lb[topic][field]), (topic, field)


def test_overrides_change_the_run_and_unknown_keys_are_refused():
    base = edan.run_scenario(str(SCENARIO), overrides={"scenario.duration": 5.0})
    softer = edan.run_scenario(str(SCENARIO), overrides={"scenario.duration": 5.0, "control.admittance.d_adm": [400.0, 60.0]})
    assert base["ticks"] == 5000
    assert softer["metrics"]["chair_travel_m"] < base["metrics"]["chair_travel_m"], "more admittance damping, less travel"
    with pytest.raises(ValueError, match="control.admittance.d_admm"):
        edan.run_scenario(str(SCENARIO), overrides={"control.admittance.d_admm": 1.0})
    with pytest.raises(ValueError, match="controller.k_wb"):
        edan.run_scenario(str(SCENARIO), overrides={"controller.k_wb": 1.0})
    with pytest.raises(ValueError, match="control.impedance.k_trans"):
        edan.run_scenario(str(SCENARIO), overrides={"control.impedance.k_trans": -5.0})


def _short_run(seed):
    return edan.run_scenario(str(SCENARIO), seed=seed, overrides={"scenario.duration": 2.0})["metrics"]["chair_travel_m"]


def test_runs_in_a_process_pool():
    with ProcessPoolExecutor(2) as pool:
        out = list(pool.map(_short_run, [1, 2, 1]))
    assert out[0] == out[2], "same seed, same result in another process"


def test_bad_inputs_raise_clear_errors(arm):
    with pytest.raises(ValueError, match="expected 8 values, got 3"):
        arm.gravity(np.zeros(3))
    with pytest.raises(ValueError, match=r"q\[2\] = NaN is not finite"):
        arm.gravity(np.array([0, 0, np.nan, 0, 0, 0, 0, 0.0]))
    with pytest.raises(TypeError):
        arm.gravity(np.zeros(8, dtype=np.int32))
    with pytest.raises(ValueError, match=r"expected shape \(N, 8\)"):
        arm.gravity_batch(np.zeros((4, 7)))
    with pytest.raises(ValueError, match='unknown frame "nose"'):
        arm.frame_placement(np.zeros(8), "nose")
    with pytest.raises(ValueError, match='reference "sideways"'):
        arm.frame_jacobian(np.zeros(8), "tcp", "sideways")
    with pytest.raises(FileNotFoundError):
        edan.Model.from_urdf("/nonexistent.urdf")
    with pytest.raises(FileNotFoundError):
        edan.read_log("/nonexistent.mcap")
    with pytest.raises(ValueError, match="not an MCAP file"):
        p = ROOT / "target" / "not_mcap.mcap"
        p.write_bytes(b"hello")
        edan.read_log(p)
    with pytest.raises(FileNotFoundError):
        edan.run_scenario("/nonexistent.toml")


def test_plots_from_a_real_run(tmp_path):
    import sys

    rec = tmp_path / "run.mcap"
    edan.run_scenario(str(SCENARIO), overrides={"scenario.duration": 3.0}, record=str(rec))
    out = subprocess.run([sys.executable, "-m", "edan_wbc.plots", str(rec), "--out", str(tmp_path / "fig")], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    files = sorted(p.name for p in (tmp_path / "fig").iterdir())
    assert files == ["fig10_following.png", "fig4_odometry.png", "fig5_velocity.png", "fig7_topdown.png", "fig8_springs.png"]
    for f in (tmp_path / "fig").iterdir():
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and f.stat().st_size > 10_000
    bad = subprocess.run([sys.executable, "-m", "edan_wbc.plots", "/nonexistent.mcap"], capture_output=True, text=True)
    assert bad.returncode == 2 and "nonexistent.mcap" in bad.stderr


def test_the_readme_python_example_runs_as_printed(monkeypatch):
    import os
    import re

    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    monkeypatch.chdir(ROOT)
    ns = {}
    try:
        exec(compile(code, "README.md", "exec"), ns)
        assert ns["log"]["/state"]["eta"].shape == (9000, 2)
        assert ns["res"]["passed"] in (True, False) and ns["df"].shape[0] == 9000
    finally:
        if os.path.exists(ROOT / "run.mcap"):
            os.remove(ROOT / "run.mcap")


def test_the_installed_package_says_what_it_is():
    import importlib.metadata as md
    import tomllib
    cargo = tomllib.loads((ROOT / "Cargo.toml").read_text())
    meta = md.metadata("edan-wbc")
    assert md.version("edan-wbc") == cargo["workspace"]["package"]["version"], "the version is the crate's"
    assert meta["License-Expression"] == cargo["workspace"]["package"]["license"]
    assert {"plots", "pandas", "dask"} <= set(meta.get_all("Provides-Extra"))
    assert any(u.startswith("Repository") for u in meta.get_all("Project-URL"))
    assert "edan_wbc.read_log" in meta.get_payload() or "read_log" in (meta["Description"] or meta.get_payload())
