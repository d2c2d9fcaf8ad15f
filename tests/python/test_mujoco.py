"""The simulator's arm against MuJoCo: the unforced, frictionless arm released inside its
joint limits, integrated by edan-sim at the scenes' 1 ms step, against MuJoCo's RK4 at
0.1 ms on the same URDF (the reference), over 0.3 s."""
import importlib.util
import xml.etree.ElementTree as ET

import mujoco
import numpy as np

from conftest import ROOT, run_example

Q0 = [0.3, 0.4, -0.2, 0.9, 0.1, -0.7, 0.5, 0.2]


def _bench():
    spec = importlib.util.spec_from_file_location("bench_mujoco", ROOT / "scripts" / "bench_mujoco.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def mujoco_arm(dt):
    tree = _bench().urdf_as_mjcf()
    root = tree.getroot()
    for body in root.iter("body"):
        for j in list(body.findall("joint")):
            if j.get("name") in _bench().WHEELS:
                body.remove(j)
    opt = root.find("option")
    if opt is None:
        opt = ET.SubElement(root, "option")
    opt.set("timestep", str(dt))
    opt.set("integrator", "RK4")
    flag = opt.find("flag")
    if flag is None:
        flag = ET.SubElement(opt, "flag")
    flag.set("contact", "disable")
    flag.set("limit", "disable")
    return mujoco.MjModel.from_xml_string(ET.tostring(root, encoding="unicode"))


def test_the_free_swing_matches_mujoco_rk4():
    m = mujoco_arm(1e-4)
    assert m.nv == 8
    d = mujoco.MjData(m)
    names = [f"arm_joint_{k}" for k in range(8)]
    adr = [m.jnt_qposadr[m.joint(n).id] for n in names]
    for k, a in enumerate(adr):
        d.qpos[a] = Q0[k]
    ref = [d.qpos[adr].copy()]
    for step in range(1, 3001):
        mujoco.mj_step(m, d)
        if step % 10 == 0:
            ref.append(d.qpos[adr].copy())
    ref = np.array(ref)
    ours = run_example("arm_swing", {"q0": Q0, "dt": 0.001, "duration": 0.3, "every": 1}, package="edan-sim")
    q = np.array(ours["q"])
    assert q.shape == ref.shape
    err = np.abs(q - ref).max()
    travel = np.abs(ref[-1] - ref[0]).max()
    print(f"\nfree swing 0.3 s: largest joint travel {travel:.3f} rad, edan-sim (1 ms) vs MuJoCo RK4 (0.1 ms): {err:.2e} rad")
    lo = np.array([m.jnt_range[m.joint(n).id][0] for n in names])
    hi = np.array([m.jnt_range[m.joint(n).id][1] for n in names])
    assert (ref > lo).all() and (ref < hi).all(), "the reference swing must stay inside the joint limits"
    assert travel > 0.1, "the arm should swing"
    assert err < 1e-3, f"edan-sim differs from MuJoCo RK4 by {err} rad"
