#!/usr/bin/env python3
"""A task state's arm posture (`posture = [...]` in assets/tasks/*.toml): the inverse
kinematics of a hand pose in C, continuous from a start posture (damped least squares with the
start posture pulled in the null space, so the solution stays on the start's branch), with A0
held at a chosen tilt and every joint kept inside the URDF's limits.

    scripts/task_posture.py --pose 0.773 0.208 0.952 0.008 1.3 -0.01 \
        --start 0.1 -0.18 0.67 0.09 1.93 0 -0.05 0.1 --a0 0.1

The pose is the hand's position (m) and rotation vector (rad) in C, as the recordings' `/state`
`ee_target` has it (the door task's grasp pose after `align`). Needs the Python module
(`scripts/test` builds it into .venv).
"""
import argparse

import numpy as np

import edan_wbc


def rot(v):
    th = np.linalg.norm(v)
    if th < 1e-12:
        return np.eye(3)
    k = v / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


def log(R):
    th = np.arccos(np.clip((np.trace(R) - 1) / 2, -1, 1))
    if th < 1e-9:
        return np.zeros(3)
    return np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]]) / (2 * np.sin(th)) * th


def posture(model, pose, start, a0, iters=2000, pull=0.05):
    lim = np.asarray(model.limits)
    goal_p, goal_r = np.asarray(pose[:3]), rot(np.asarray(pose[3:]))
    q = np.array(start, float)
    q[0] = a0
    q_start = q.copy()
    for _ in range(iters):
        f = np.asarray(model.frame_placement(q, "tcp"))
        err = np.r_[goal_p - f[:3, 3], log(goal_r @ f[:3, :3].T)]
        j = np.asarray(model.frame_jacobian(q, "tcp"))
        j[:, 0] = 0.0  # A0 held
        jp = j.T @ np.linalg.inv(j @ j.T + 1e-4 * np.eye(6))
        q = q + jp @ (0.1 * err) + (np.eye(len(q)) - jp @ j) @ (pull * (q_start - q))
        q = np.clip(q, lim[:, 0] + 1e-3, lim[:, 1] - 1e-3)
        q[0] = a0
    return q, float(np.linalg.norm(err))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--pose", type=float, nargs=6, required=True, metavar="X", help="x y z rx ry rz in C")
    ap.add_argument("--start", type=float, nargs=8, required=True, metavar="Q", help="the start posture, rad")
    ap.add_argument("--a0", type=float, default=0.1, help="A0's tilt, rad (positive: outward, away from the chair)")
    a = ap.parse_args()
    model = edan_wbc.Model.from_urdf(None, "fixed")
    q, err = posture(model, a.pose, a.start, a.a0)
    lim = np.asarray(model.limits)
    margin = np.min(np.minimum(q - lim[:, 0], lim[:, 1] - q))
    print(f"# pose error {err:.1e}, smallest joint-limit margin {margin:.2f} rad")
    print("posture = [" + ", ".join(f"{v:.2f}" for v in q) + "]")


if __name__ == "__main__":
    main()
