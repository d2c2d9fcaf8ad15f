"""Shared fixtures: the repository root, the packaged URDF, and a runner for the Rust
oracle-dump example (built by `cargo test --release`, which builds examples)."""
import json
import pathlib
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
URDF = ROOT / "assets" / "edan.urdf"


def run_example(name, payload, package="edan-model"):
    """Run `cargo run --release --example NAME` with a JSON payload on stdin."""
    # `cargo run` rebuilds only when the sources changed (cargo test --release has built it).
    cmd = ["cargo", "run", "--release", "-q", "-p", package, "--example", name, "--"]
    out = subprocess.run(cmd, input=json.dumps(payload), capture_output=True, text=True, cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"{name} failed: {out.stderr}")
    return json.loads(out.stdout)


@pytest.fixture(scope="session")
def urdf():
    return str(URDF)
