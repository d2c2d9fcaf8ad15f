"""Figures of the paper from a run: ``python -m edan_wbc.plots run.mcap --out DIR``.

Writes PNGs (matplotlib, no display needed):
- ``fig4_odometry.png``: odometry against ground truth, top-down (paper Fig. 4);
- ``fig5_velocity.png``: commanded against actual forward and angular velocity (Fig. 5);
- ``fig7_topdown.png``: the hand and the chair seen from above (Fig. 7);
- ``fig8_springs.png``: virtual-spring elongations h1, h2 and the commanded platform
  velocities of whole-body control (Fig. 8);
- ``fig10_following.png``: the estimated force/torque on the platform and the resulting
  velocities in following mode (Fig. 10).
Figures whose data the run lacks (no ground truth) are skipped with a note.
"""
from __future__ import annotations

import argparse
import pathlib
import sys

import numpy as np


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _start_frame(chair):
    """Ground-truth poses in the frame of the first pose (where odometry starts)."""
    x0, y0, th0 = chair[0]
    c, s = np.cos(th0), np.sin(th0)
    dx, dy = chair[:, 0] - x0, chair[:, 1] - y0
    return np.stack([c * dx + s * dy, -s * dx + c * dy, chair[:, 2] - th0], axis=1)


def _chassis_footprint():
    """Centre (x, y) and size (x, y) of the chassis collision box of the packaged URDF's
    base_link, in the chair frame C."""
    import xml.etree.ElementTree as ET

    from . import default_urdf

    link = ET.parse(default_urdf).getroot().find("link[@name='base_link']")
    col = link.find("collision")
    xyz = [float(v) for v in col.find("origin").get("xyz").split()]
    size = [float(v) for v in col.find("geometry/box").get("size").split()]
    return (xyz[0], xyz[1]), (size[0], size[1])


def _draw_room(ax, scene_toml, gt):
    """Walls and the door leaf (closed, and at its widest opening) from the recorded scene."""
    import math

    try:
        import tomllib  # Python 3.11+; on 3.10 the room is not drawn
    except ImportError:
        return
    try:
        scene = tomllib.loads(scene_toml) if scene_toml else {}
    except tomllib.TOMLDecodeError:
        return
    for w in scene.get("walls", []):
        (cx, cy, _), (sx, sy, _) = w["center"], w["size"]
        yaw = w.get("yaw", 0.0)
        c, s_ = math.cos(yaw), math.sin(yaw)
        pts = [(-sx / 2, -sy / 2), (sx / 2, -sy / 2), (sx / 2, sy / 2), (-sx / 2, sy / 2), (-sx / 2, -sy / 2)]
        ax.fill([cx + c * a - s_ * b for a, b in pts], [cy + s_ * a + c * b for a, b in pts], color="tan", alpha=0.7, lw=0)
    d = scene.get("door")
    if d:
        hx, hy = d["hinge"]
        a0 = math.atan2(d["along"][1], d["along"][0])
        sign = d.get("opening_sign", 1.0)
        for angle, style in [(0.0, ":"), (float(np.max(gt["door_angle"])), "-")]:
            a = a0 + sign * angle
            ax.plot([hx, hx + d["width"] * math.cos(a)], [hy, hy + d["width"] * math.sin(a)], style, color="saddlebrown", lw=3,
                    label="door (closed, widest)" if angle == 0.0 else None)


def make_figures(log, out) -> list[pathlib.Path]:
    """Write the figures of `log` (an ``edan_wbc.Log``) into directory `out`; returns the files."""
    plt = _plt()
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    st = log["/state"]
    t = st["time_ns"] * 1e-9
    written = []
    gt = log["/ground_truth"] if "/ground_truth" in log else None

    def save(fig, name):
        p = out / name
        fig.tight_layout()
        fig.savefig(p, dpi=110)
        plt.close(fig)
        written.append(p)

    if gt is not None:
        truth = _start_frame(gt["chair"])
        fig, ax = plt.subplots(figsize=(6, 5))
        ax.plot(truth[:, 0], truth[:, 1], label="ground truth")
        ax.plot(st["chair_pose"][:, 0], st["chair_pose"][:, 1], "--", label="odometry")
        ax.set_xlabel("x [m]"), ax.set_ylabel("y [m]"), ax.axis("equal"), ax.legend(), ax.set_title("Fig. 4: odometry")
        save(fig, "fig4_odometry.png")

        fig, axs = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
        for k, (name, unit) in enumerate([("forward", "m/s"), ("angular", "rad/s")]):
            axs[k].plot(t, st["eta_cmd"][:, k], label="commanded")
            axs[k].plot(t, gt["chair_eta"][:, k], label="actual")
            axs[k].set_ylabel(f"{name} [{unit}]")
            axs[k].legend()
        axs[1].set_xlabel("t [s]")
        axs[0].set_title("Fig. 5: platform velocity tracking")
        save(fig, "fig5_velocity.png")

        fig, ax = plt.subplots(figsize=(7, 6))
        _draw_room(ax, log.metadata.get("scene_toml", ""), gt)
        ax.plot(gt["chair"][:, 0], gt["chair"][:, 1], label="chair (C)")
        ax.plot(gt["ee"][:, 0], gt["ee"][:, 1], label="hand (E)")
        # Numbered chair footprints along the way, as the paper's arrows (the chassis box of
        # the URDF's base_link, in C).
        (bx, by), (sx, sy) = _chassis_footprint()
        n_marks = 8
        idx = np.linspace(0, len(t) - 1, n_marks).astype(int)
        for k, i in enumerate(idx):
            x, y, th = gt["chair"][i]
            c, s_ = np.cos(th), np.sin(th)
            corners = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1], [1, 1]]) * [sx / 2, sy / 2] + [bx, by]
            pts = np.c_[x + c * corners[:, 0] - s_ * corners[:, 1], y + s_ * corners[:, 0] + c * corners[:, 1]]
            ax.plot(pts[:, 0], pts[:, 1], color="grey", lw=0.6, alpha=0.6)
            ax.arrow(x, y, 0.2 * c, 0.2 * s_, head_width=0.04, color="grey")
            ax.annotate(str(k + 1), (x - 0.1 * c, y - 0.1 * s_), fontsize=8, color="dimgrey")
        xy = np.r_[gt["chair"][:, :2], gt["ee"][:, :2]]
        lo, hi = xy.min(axis=0) - 0.8, xy.max(axis=0) + 0.8
        ax.set_xlim(lo[0], hi[0]), ax.set_ylim(lo[1], hi[1]), ax.set_aspect("equal")
        ax.set_xlabel("x [m]"), ax.set_ylabel("y [m]"), ax.legend(loc="upper left", fontsize=8), ax.set_title("Fig. 7: top-down view")
        save(fig, "fig7_topdown.png")
    else:
        print("no /ground_truth channel: Fig. 4, 5 and 7 skipped", file=sys.stderr)

    fig, axs = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    axs[0].plot(t, st["h"][:, 0], label="h1 (forward)")
    axs[0].plot(t, st["h"][:, 1], label="h2 (lateral)")
    axs[0].set_ylabel("elongation [m]"), axs[0].legend(), axs[0].set_title("Fig. 8: virtual springs and platform commands")
    axs[1].plot(t, st["eta_cmd"][:, 0], label="v_d [m/s]")
    axs[1].plot(t, st["eta_cmd"][:, 1], label="ω_d [rad/s]")
    axs[1].set_xlabel("t [s]"), axs[1].legend()
    save(fig, "fig8_springs.png")

    fig, axs = plt.subplots(2, 1, figsize=(8, 5), sharex=True)
    axs[0].plot(t, st["tau_b"][:, 0], label="force [N]")
    axs[0].plot(t, st["tau_b"][:, 1], label="torque [N·m]")
    axs[0].set_ylabel("τ_b"), axs[0].legend(), axs[0].set_title("Fig. 10: following mode")
    axs[1].plot(t, st["eta"][:, 0], label="v [m/s]")
    axs[1].plot(t, st["eta"][:, 1], label="ω [rad/s]")
    axs[1].set_xlabel("t [s]"), axs[1].legend()
    save(fig, "fig10_following.png")
    return written


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m edan_wbc.plots", description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("recording", help="an MCAP file of `edan sim run` or `edan daemon --record`")
    ap.add_argument("--out", default="figures", help="output directory (default: figures)")
    a = ap.parse_args(argv)
    from . import read_log

    try:
        log = read_log(a.recording)
    except (OSError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    for p in make_figures(log, a.out):
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
