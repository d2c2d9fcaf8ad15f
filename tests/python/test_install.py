"""Installed edan runs with no checkout present: `cargo install --path crates/edan-cli` and a
maturin wheel are built from a copy of the source tree, the copy is removed, and from a
scratch directory (a fresh HOME, a minimal environment) the installed `edan demo` runs the
door task and the installed wheel loads the model and runs a packaged scenario by name.

The builds share this checkout's target directory (see `_copy_source`), and edan-cli names
the features the workspace's test build unifies into nalgebra (the feature pins in the
workspace Cargo.toml), so the install compiles only edan-cli's own units: 32 s for this
whole file after `scripts/test`'s build (it was minutes when rapier was compiled again). What shows that nothing is read from a source tree:
the installed programs say their assets are the embedded ones, unpacked into the fresh
home's cache."""
import json
import os
import pathlib
import shutil
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _copy_source(dst):
    """The tracked and untracked-but-not-ignored files of this checkout (what a clone has),
    times kept. Cargo names a workspace's crates by their path relative to the workspace, so
    in the shared target directory the copy's crates are this checkout's: what the test build
    compiled is reused as it is, what differs (other features) is compiled beside it. Newer
    times would make cargo recompile the copy over this checkout's own build, leaving the
    checkout's tests a library that looks for its assets in the removed copy."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT, capture_output=True, check=True).stdout
    for rel in filter(None, files.decode().split("\0")):
        src = ROOT / rel
        if src.is_file():
            (dst / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst / rel)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    base = tmp_path_factory.mktemp("install")
    src, prefix, wheels = base / "src", base / "prefix", base / "wheels"
    _copy_source(src)
    env = dict(os.environ, CARGO_TARGET_DIR=str(ROOT / "target"))
    subprocess.run(
        ["cargo", "install", "--locked", "--quiet", "--path", str(src / "crates" / "edan-cli"), "--root", str(prefix)],
        env=env, check=True, timeout=1500,
    )
    maturin = pathlib.Path(sys.executable).with_name("maturin")
    subprocess.run(
        [str(maturin), "build", "--release", "--locked", "-q", "-m", str(src / "crates" / "edan-py" / "Cargo.toml"), "-o", str(wheels)],
        env=env, check=True, timeout=1500,
    )
    (wheel,) = wheels.glob("edan_wbc-*.whl")
    shutil.rmtree(src)
    venv = base / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    py = venv / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", "--disable-pip-version-check", str(wheel)], check=True, timeout=600)
    scratch, home = base / "scratch", base / "home"
    scratch.mkdir()
    home.mkdir()
    # Nothing of the build's environment: no cargo, no checkout, a home with no cache yet.
    clean = {"PATH": "/usr/bin:/bin", "HOME": str(home), "LANG": "C.UTF-8"}
    return {"edan": prefix / "bin" / "edan", "python": py, "scratch": scratch, "home": home, "env": clean, "src": src}


def test_installed_edan_demo_runs_the_door_task_without_a_checkout(installed):
    assert not installed["src"].exists()
    out = subprocess.run(
        [str(installed["edan"]), "demo", "--json"], cwd=installed["scratch"], env=installed["env"], capture_output=True, text=True, timeout=600
    )
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout)
    assert res["passed"] is True, res
    assert (installed["scratch"] / "door.mcap").stat().st_size > 1_000_000, "the recording is written where the user is"
    # The packaged files came out of the binary into the user's cache, not from a source tree.
    where = subprocess.run([str(installed["edan"]), "assets"], cwd=installed["scratch"], env=installed["env"], capture_output=True, text=True)
    assert where.returncode == 0, where.stderr
    assert str(installed["home"] / ".cache" / "edan") in where.stdout and "embedded in this program" in where.stdout, where.stdout
    # A scenario by name, and a name that is not one: an error naming it and the packaged ones.
    ok = subprocess.run([str(installed["edan"]), "sim", "run", "manual_drive", "--no-record"], cwd=installed["scratch"], env=installed["env"],
                        capture_output=True, text=True, timeout=600)
    assert ok.returncode == 0, ok.stderr
    bad = subprocess.run([str(installed["edan"]), "sim", "run", "dor"], cwd=installed["scratch"], env=installed["env"], capture_output=True, text=True)
    assert bad.returncode == 2 and "dor" in bad.stderr and "door" in bad.stderr, bad.stderr


def test_installed_wheel_loads_the_model_and_runs_a_packaged_scenario(installed):
    code = """
import json, numpy as np, edan_wbc
arm = edan_wbc.Model.from_urdf()
q = np.array([0, 0, -0.2, 0, 1.9, 0, 0.8, 0.0])
M = arm.mass_matrix(q)
res = edan_wbc.run_scenario("manual_drive")
print(json.dumps({"default_urdf": edan_wbc.default_urdf, "nv": arm.nv, "M_sym": float(np.abs(M - M.T).max()),
                  "passed": res["passed"], "travel": res["metrics"]["chair_travel_m"]}))
"""
    out = subprocess.run([str(installed["python"]), "-c", code], cwd=installed["scratch"], env=installed["env"], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["default_urdf"].startswith(str(installed["home"] / ".cache" / "edan")), r
    assert r["nv"] == 8 and r["M_sym"] < 1e-12
    assert r["passed"] is True and r["travel"] > 0.5, r
