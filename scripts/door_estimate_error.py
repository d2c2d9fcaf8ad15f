#!/usr/bin/env python3
"""The door task's door estimate against the simulator's truth, from a recording: each new
detection, and the estimate at each task state's entry, expressed in the chair frame (the
estimate through the odometry's chair pose, the truth through the ground-truth chair pose), so
the error is what the task's targets carry relative to the chair.

    scripts/door_estimate_error.py door.mcap --hinge 3.05 -0.3 --yaw 0.0

`--hinge` is the scene's `door.hinge` (world, m) and `--yaw` the direction of the door's push
axis in the world (rad; 0 for the packaged door, whose leaf lies along +y and opens toward
+x). Errors print in the chair frame: ahead and left (mm; depth and lateral while the chair
faces the door) and yaw (mrad). Needs the Python
module (`scripts/test` builds it into .venv).
"""
import argparse

import numpy as np

import edan_wbc


def in_chair(pose, p):
    x, y, a = pose
    c, s = np.cos(a), np.sin(a)
    dx, dy = p[0] - x, p[1] - y
    return np.array([c * dx + s * dy, -s * dx + c * dy, p[2] - a])


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("mcap")
    ap.add_argument("--hinge", type=float, nargs=2, required=True, metavar="M")
    ap.add_argument("--yaw", type=float, default=0.0)
    a = ap.parse_args()
    log = edan_wbc.read_log(a.mcap)
    st, gt = log.to_pandas("/state"), log.to_pandas("/ground_truth")
    est = st[["door[0]", "door[1]", "door[2]"]].to_numpy()
    odo = st[["chair_pose[0]", "chair_pose[1]", "chair_pose[2]"]].to_numpy()
    tru = gt[["chair[0]", "chair[1]", "chair[2]"]].to_numpy()
    t = st["time_ns"].to_numpy() * 1e-9
    truth = [a.hinge[0], a.hinge[1], a.yaw]

    def show(i, tag):
        e, g = in_chair(odo[i], est[i]), in_chair(tru[i], truth)
        err = (e - g) * 1e3
        print(f"{tag:>14} {t[i]:8.3f} s  ahead {err[0]:7.1f} mm  left {err[1]:7.1f} mm  yaw {err[2]:7.1f} mrad")

    changed = np.nonzero((est[1:] != est[:-1]).any(axis=1))[0] + 1
    for i in changed:
        show(i, "detection")
    ts = st["task_state"].to_numpy()
    for k in np.nonzero(ts[1:] != ts[:-1])[0] + 1:
        if est[k].any():
            show(k, f"state {ts[k]}")


if __name__ == "__main__":
    main()
