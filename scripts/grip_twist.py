#!/usr/bin/env python3
"""How far the lever turns in the closed hand while the door task holds it: the angle, about
the vertical, between the hand's approach axis (the tool's z) and the leaf's normal, relative
to that angle when the hand closed, from a recording's ground truth (the chair's true pose
and the door's true angle) and its joint angles (the hand by the URDF's kinematics: the
plant's kinematics are the model's; only its inertias, friction and tyres differ).

    scripts/grip_twist.py door.mcap

A real grip lets a bar turn about its own axis, not about one across it; the simulator's hold
resists a turn across the lever (ground truth's `hand_torque`, breakaway 5 N·m at about 11°),
so a task that does not turn the hand with the handle loses it. Recordings made before the
hold carried torque read 80-85° here; the demo now reads −13°, at the press's end: this is
the approach axis's turn about the vertical, and the press turns the hand about the lever's
pivot, which is not quite the approach axis (the hold's own torque then is 2.4 N·m). Needs the Python module (`scripts/test` builds it into
.venv).
"""
import sys
import tomllib

import numpy as np

import edan_wbc


def main():
    log = edan_wbc.read_log(sys.argv[1])
    door = tomllib.loads(log.metadata["scene_toml"])["door"]
    g = log.to_pandas("/ground_truth").reset_index(drop=True)
    se = log.to_pandas("/sensor").reset_index(drop=True)
    model = edan_wbc.Model.from_urdf(None, "fixed")
    a = np.asarray(door["along"], float)
    a /= np.linalg.norm(a)
    n = min(len(g), len(se))
    held = se["hand_state"].values[:n] == 1
    if not held.any():
        print("the hand never holds the lever")
        return
    q = np.stack([se[f"arm_q[{k}]"].values[:n] for k in range(8)], axis=1)
    rel = np.full(n, np.nan)
    for i in np.flatnonzero(held):
        th = g["chair[2]"].values[i]
        z = model.frame_placement(q[i], "tcp")[:3, 2]
        zx, zy = np.cos(th) * z[0] - np.sin(th) * z[1], np.sin(th) * z[0] + np.cos(th) * z[1]
        phi = door["opening_sign"] * g["door_angle"].values[i]
        leaf = np.array([a[0] * np.cos(phi) - a[1] * np.sin(phi), a[0] * np.sin(phi) + a[1] * np.cos(phi)])
        # The angle of the tool's horizontal projection against the leaf's direction.
        rel[i] = np.arctan2(zy, zx) - np.arctan2(leaf[1], leaf[0])
    first = np.flatnonzero(held)[0]
    twist = np.unwrap(rel[held]) - rel[first]
    t = g["time_ns"].values[:n][held] / 1e9
    k = np.argmax(np.abs(twist))
    print(f"held {held.sum() / 1000:.1f} s from {t[0]:.2f} s; the lever turned in the hand by up to "
          f"{np.degrees(twist[k]):+.1f}° (at {t[k]:.2f} s, the leaf then at {np.degrees(g['door_angle'].values[:n][held][k]):.1f}°)")


if __name__ == "__main__":
    main()
