"""Combine Pinocchio's timings with criterion's (target/criterion/*/new/estimates.json,
median) into the BENCHMARKS.md table."""
import json
import pathlib
import platform
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
ROWS = [
    ("fk", "forward kinematics (8 joints)"),
    ("two_frame_jacobians", "FK + end-effector and elbow frame Jacobians"),
    ("crba", "joint-space inertia M (CRBA)"),
    ("gravity", "gravity torques g"),
    ("coriolis_matrix", "Coriolis matrix C"),
    ("rnea", "RNEA"),
    ("nonlinear_effects", "nonlinear effects C·v + g"),
    ("frame_jacobian_time_variation", "end-effector J̇ (after FK with velocities)"),
    ("tick_update", "per-tick update: FK + 2 Jacobians + M + C + g"),
]


def criterion(name):
    est = ROOT / "target" / "criterion" / name / "new" / "estimates.json"
    return json.loads(est.read_text())["median"]["point_estimate"]


def main():
    pin = dict(l.split() for l in pathlib.Path(sys.argv[1]).read_text().split("\n") if l.strip())
    cpu = subprocess.run(["sh", "-c", "grep -m1 'model name' /proc/cpuinfo | cut -d: -f2"], capture_output=True, text=True).stdout.strip()
    lines = [
        f"Machine: {cpu}, {platform.system()} {platform.machine()}; both sides built with -O3 / cargo `bench` profile, no -march=native.",
        "",
        "| algorithm | edan-model (µs) | Pinocchio C++ (µs) | edan / Pinocchio |",
        "|---|---|---|---|",
    ]
    for key, label in ROWS:
        ours = criterion(key) / 1000.0
        theirs = float(pin[key]) / 1000.0
        lines.append(f"| {label} | {ours:.3f} | {theirs:.3f} | {ours / theirs:.2f} |")
    ours = criterion("tick_update_separate_calls") / 1000.0
    lines.append(f"| per-tick update as separate calls (edan) | {ours:.3f} | {float(pin['tick_update']) / 1000.0:.3f} | {ours / (float(pin['tick_update']) / 1000.0):.2f} |")
    lines.append(f"| reduced whole-body dynamics, 17 → 10 coordinates (edan only) | {criterion('reduced_dynamics_17dof') / 1000.0:.3f} | — | — |")
    table = "\n".join(lines)
    print(table)
    if len(sys.argv) > 2 and sys.argv[2] == "--write":
        path = ROOT / "BENCHMARKS.md"
        text = path.read_text()
        start, end = text.index("<!-- table -->"), text.index("<!-- /table -->")
        path.write_text(text[:start] + "<!-- table -->\n" + table + "\n" + text[end:])


if __name__ == "__main__":
    main()
