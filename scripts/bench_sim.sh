#!/usr/bin/env bash
# Step time of edan-sim (criterion) and of MuJoCo on equivalent scenes, in one run on this
# machine; prints the BENCHMARKS.md rows. Not part of CI.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
[ -x "$VENV/bin/python" ] || python3 -m venv "$VENV"
"$VENV/bin/pip" install -q mujoco
cargo bench -q -p edan-sim --bench sim -- --noplot > target/sim-bench.txt 2>&1
"$VENV/bin/python" scripts/bench_mujoco.py > target/mujoco-bench.txt
"$VENV/bin/python" - <<'PY'
import json, pathlib
root = pathlib.Path(".")
mj = {l.split()[0]: float(l.split()[1]) for l in (root / "target/mujoco-bench.txt").read_text().splitlines() if l.strip()}
def crit(name):
    return json.loads((root / "target/criterion" / name / "new/estimates.json").read_text())["median"]["point_estimate"] / 1000.0
print("| scene (1 ms steps) | edan-sim on Rapier (µs/step) | MuJoCo (µs/step) | ratio | real-time factor (edan-sim) |")
print("|---|---|---|---|---|")
for key, mjkey, label in [
    ("arm_alone_step", "arm_alone_step", "arm alone, 8 DoF (1 substep, scene default)"),
    ("arm_alone_step_4_substeps", "arm_alone_step", "arm alone, 8 DoF (4 substeps, validation setting)"),
    ("door_scene_step", "door_scene_step", "full door scene: chair, arm, wheels, casters, door (1 substep)"),
    ("door_scene_step_4_substeps", "door_scene_step", "full door scene (4 substeps)"),
]:
    ours = crit(key)
    print(f"| {label} | {ours:.1f} | {mj[mjkey]:.1f} | {ours / mj[mjkey]:.1f} | {1000.0 / ours:.1f}× |")
print(f"| one 320×240 depth image (ray cast) | {crit('depth_image_320x240'):.0f} | — | — | — |")
PY
