"""Shared fixtures: the repository root, the packaged URDF, and a runner for the Rust
oracle-dump example (built by `cargo test --release`, which builds examples)."""
import json
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
URDF = ROOT / "assets" / "edan.urdf"


def _fresh(exe, package):
    """The example binary exists and is newer than every source it is built from."""
    if not exe.exists():
        return False
    built = exe.stat().st_mtime
    crate = ROOT / "crates" / package
    return all(p.stat().st_mtime <= built for p in crate.rglob("*.rs"))


def run_example(name, payload, package="edan-model"):
    """Run the example NAME (built by `cargo test --release --workspace`) with a JSON
    payload on stdin. `cargo run -p` alone would resolve features for one package and
    rebuild half the dependency tree, so the workspace build's binary is used when fresh."""
    exe = ROOT / "target" / "release" / "examples" / name
    if _fresh(exe, package):
        cmd = [str(exe)]
    else:
        cmd = ["cargo", "run", "--release", "-q", "-p", package, "--example", name, "--"]
    out = subprocess.run(cmd, input=json.dumps(payload), capture_output=True, text=True, cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"{name} failed: {out.stderr}")
    return json.loads(out.stdout)


@pytest.fixture(scope="session")
def urdf():
    return str(URDF)


def edan_binary():
    """target/release/edan, built by `cargo test --release --workspace` (edan-cli's
    integration tests need it); rebuilt here if missing."""
    exe = ROOT / "target" / "release" / "edan"
    if not exe.exists():
        subprocess.run(["cargo", "build", "--release", "-q", "-p", "edan-cli", "--locked"], cwd=ROOT, check=True)
    return str(exe)
