"""Time MuJoCo on scenes equivalent to edan-sim's benchmarks, on the same machine, in the
same run as `cargo bench -p edan-sim --bench sim`:

- arm alone: assets/edan.urdf through MuJoCo's URDF importer, chair fixed, wheels and
  casters removed, 8 arm joints, 1 ms steps;
- door scene: the same robot on a planar base (slide x, slide y, hinge z), its wheels and
  casters as joints, floor, walls and a door leaf on a hinge with a lever on a hinge.

Each scene is timed with MuJoCo's default (semi-implicit Euler) through the Python `mj_step`
loop and through the C rollout loop (the C-API step), and with its RK4 (edan-sim integrates the
robot by RK4) through the C loop. Prints `name median_us` lines. Usage: python scripts/bench_mujoco.py
"""
import pathlib
import statistics
import sys
import time
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
WHEELS = ["wheel_right_joint", "wheel_left_joint", "caster_right_swivel_joint",
          "caster_right_wheel_joint", "caster_left_swivel_joint", "caster_left_wheel_joint"]


def urdf_as_mjcf():
    urdf = (ROOT / "assets" / "edan.urdf").read_text()
    # MuJoCo's URDF importer: keep fixed links as separate bodies merged (fusestatic).
    urdf = urdf.replace('<robot name="edan">', '<robot name="edan"><mujoco><compiler discardvisual="true" fusestatic="true"/></mujoco>')
    m = mujoco.MjModel.from_xml_string(urdf)
    path = "/tmp/edan_mj.xml"
    mujoco.mj_saveLastXML(path, m)
    return ET.parse(path)


def arm_alone():
    tree = urdf_as_mjcf()
    for body in tree.iter("body"):
        for j in list(body.findall("joint")):
            if j.get("name") in WHEELS:
                body.remove(j)
    opt = tree.getroot().find("option")
    if opt is None:
        opt = ET.SubElement(tree.getroot(), "option")
    opt.set("timestep", "0.001")
    return mujoco.MjModel.from_xml_string(ET.tostring(tree.getroot(), encoding="unicode"))


def door_scene():
    tree = urdf_as_mjcf()
    root = tree.getroot()
    wb = root.find("worldbody")
    chassis = ET.Element("body", {"name": "chassis", "pos": "1.2 0 0"})
    ET.SubElement(chassis, "joint", {"name": "root_x", "type": "slide", "axis": "1 0 0"})
    ET.SubElement(chassis, "joint", {"name": "root_y", "type": "slide", "axis": "0 1 0"})
    ET.SubElement(chassis, "joint", {"name": "root_theta", "type": "hinge", "axis": "0 0 1"})
    # The chassis' own inertia (MuJoCo moved the root link's inertia to the world).
    ET.SubElement(chassis, "inertial", {"pos": "-0.15 0 0.4", "mass": "280", "diaginertia": "9 18 20"})
    for child in list(wb):
        wb.remove(child)
        chassis.append(child)
    wb.append(chassis)
    ET.SubElement(wb, "geom", {"name": "floor", "type": "plane", "size": "20 20 0.1", "contype": "0", "conaffinity": "0"})
    for c, s in [("3.05 -1.65 1.1", "0.05 1.35 1.1"), ("3.05 1.825 1.1", "0.05 1.175 1.1")]:
        ET.SubElement(wb, "geom", {"type": "box", "pos": c, "size": s})
    leaf = ET.SubElement(wb, "body", {"name": "leaf", "pos": "3.05 0.65 0"})
    ET.SubElement(leaf, "joint", {"name": "hinge", "type": "hinge", "axis": "0 0 1", "range": "0 1.75", "limited": "true", "frictionloss": "1"})
    ET.SubElement(leaf, "geom", {"type": "box", "pos": "0 -0.475 1.01", "size": "0.02 0.475 1.0", "mass": "30"})
    lever = ET.SubElement(leaf, "body", {"name": "lever", "pos": "-0.07 -0.88 0.95"})
    ET.SubElement(lever, "joint", {"name": "lever", "type": "hinge", "axis": "1 0 0", "range": "0 0.785", "limited": "true", "stiffness": "2"})
    ET.SubElement(lever, "geom", {"type": "box", "pos": "0 0.065 0", "size": "0.012 0.065 0.012", "mass": "0.3"})
    opt = root.find("option")
    if opt is None:
        opt = ET.SubElement(root, "option")
    opt.set("timestep", "0.001")
    return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))


def time_steps(model, n=20000, batches=7):
    data = mujoco.MjData(model)
    data.ctrl[:] = 0
    for _ in range(1000):
        mujoco.mj_step(model, data)
    per = []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(n // batches):
            data.qfrc_applied[:] = 0.5
            mujoco.mj_step(model, data)
        per.append((time.perf_counter() - t0) / (n // batches) * 1e6)
    return statistics.median(per), model.nv


def time_rollout(model, n=20000, batches=7):
    """Steps timed inside MuJoCo's C rollout loop (`mujoco.rollout`, one thread): the
    C-API step without Python's per-step overhead. Applied joint forces 0.5 as above."""
    from mujoco import rollout
    data = mujoco.MjData(model)
    data.qfrc_applied[:] = 0.5
    for _ in range(1000):
        mujoco.mj_step(model, data)
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    state = np.empty(mujoco.mj_stateSize(model, spec))
    mujoco.mj_getState(model, data, state, spec)
    ctrl_spec = mujoco.mjtState.mjSTATE_QFRC_APPLIED
    control = np.full((1, n // batches, model.nv), 0.5)
    per = []
    for _ in range(batches):
        t0 = time.perf_counter()
        rollout.rollout(model, data, state[None, :], control, control_spec=ctrl_spec)
        per.append((time.perf_counter() - t0) / (n // batches) * 1e6)
    return statistics.median(per)


def main():
    for name, build in [("arm_alone_step", arm_alone), ("door_scene_step", door_scene)]:
        m = build()
        us, nv = time_steps(m)
        print(f"{name} {us:.2f} nv={nv}")
        print(f"{name}_c {time_rollout(m):.2f} nv={nv}")
        # The same scene with MuJoCo's RK4, the integrator class of edan-sim's robot.
        m.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
        print(f"{name}_rk4_c {time_rollout(m):.2f} nv={nv}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
