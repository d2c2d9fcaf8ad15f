#!/usr/bin/env bash
# Step time of edan-sim (criterion) and of MuJoCo on equivalent scenes, in one run on this
# machine; prints the BENCHMARKS.md rows. Not part of CI.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/pip" install -q mujoco==4.1.0
cargo bench -q -p edan-sim --bench sim -- --noplot > target/sim-bench.txt 2>&1
"$VENV/bin/python" scripts/bench_mujoco.py > target/mujoco-bench.txt
"$VENV/bin/python" - <<'PY'
import json, pathlib
root = pathlib.Path(".")
mj = {l.split()[0]: float(l.split()[1]) for l in (root / "target/mujoco-bench.txt").read_text().splitlines() if l.strip()}
def crit(name):
    return json.loads((root / "target/criterion" / name / "new/estimates.json").read_text())["median"]["point_estimate"] / 1000.0
print("| scene (1 ms steps) | edan-sim (µs/step) | MuJoCo Euler, C loop (µs/step) | ratio | MuJoCo Euler, Python loop | MuJoCo RK4, C loop | ratio |")
print("|---|---|---|---|---|---|---|")
for key, label in [
    ("arm_alone_step", "arm alone, 8 DoF"),
    ("door_scene_step", "full door scene: chair, arm, wheels, casters, door"),
]:
    ours = crit(key)
    c, py, r = mj[key + "_c"], mj[key], mj[key + "_rk4_c"]
    print(f"| {label} | {ours:.1f} | {c:.1f} | {ours / c:.1f} | {py:.1f} | {r:.1f} | {ours / r:.1f} |")
print(f"| one 320×240 depth image (ray cast) | {crit('depth_image_320x240') / 1000.0:.1f} ms | — | — | — | — | — |")
PY
