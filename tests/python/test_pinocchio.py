"""edan-model against Pinocchio (the `pin` package), an independent implementation, on
the same assets/edan.urdf.

The arm model (wheels and casters locked, fixed root at the chair frame C) is compared at
250 random configurations, velocities and accelerations within the joint limits: frame
placements, frame Jacobians of the end-effector and the elbow in three reference frames and
their time variation, M, C, C·v, g, RNEA and nle. The 17-coordinate whole-body model (the
chair on a planar root with wheels and casters) is compared the same way for M, C, g, RNEA.
Agreement is required within 1e-9 relative to the magnitude of each quantity.
"""
import numpy as np
import pinocchio as pin
import pytest

from conftest import run_example

RTOL = 1e-9
ARM_LOCKED = [
    "wheel_right_joint", "wheel_left_joint",
    "caster_right_swivel_joint", "caster_right_wheel_joint",
    "caster_left_swivel_joint", "caster_left_wheel_joint",
]
FRAMES = ["tcp", "elbow", "arm_mount", "camera_optical", "hand"]
G = 9.80665


def planar_root_urdf(urdf):
    """The same URDF with the planar root written as three plain joints (prismatic x,
    prismatic y, revolute z between massless links). Pinocchio's composite joint would do
    the same kinematically, but its Jacobian time variation (and so its Coriolis matrix)
    assumes a motion subspace constant in the joint frame, which a composite joint does
    not have."""
    text = open(urdf).read()
    chain = """
  <link name="root_x_link"/>
  <link name="root_y_link"/>
  <joint name="root_x" type="prismatic"><parent link="root_x_link"/><child link="root_y_link"/>
    <axis xyz="1 0 0"/><limit lower="-1000" upper="1000" effort="0" velocity="0"/></joint>
  <link name="root_theta_link"/>
  <joint name="root_y" type="prismatic"><parent link="root_y_link"/><child link="root_theta_link"/>
    <axis xyz="0 1 0"/><limit lower="-1000" upper="1000" effort="0" velocity="0"/></joint>
  <joint name="root_theta" type="revolute"><parent link="root_theta_link"/><child link="base_link"/>
    <axis xyz="0 0 1"/><limit lower="-1000" upper="1000" effort="0" velocity="0"/></joint>
"""
    i = text.index('<robot name="edan">') + len('<robot name="edan">')
    return text[:i] + chain + text[i:]


def pin_model(urdf, whole_body):
    if whole_body:
        model = pin.buildModelFromXML(planar_root_urdf(urdf))
    else:
        full = pin.buildModelFromUrdf(urdf)
        ids = [full.getJointId(n) for n in ARM_LOCKED]
        model = pin.buildReducedModel(full, ids, pin.neutral(full))
    model.gravity.linear = np.array([0.0, 0.0, -G])
    return model


def to_pin(model, names, q_ours):
    """Our angle coordinates (ordered as `names`) -> Pinocchio's q (cos/sin for
    continuous joints) and a velocity permutation."""
    q = np.zeros(model.nq)
    vperm = []
    for jid in range(1, model.njoints):
        jm = model.joints[jid]
        name = model.names[jid]
        k = names.index(name)
        if jm.nq == 2:
            q[jm.idx_q] = np.cos(q_ours[k])
            q[jm.idx_q + 1] = np.sin(q_ours[k])
        else:
            q[jm.idx_q] = q_ours[k]
        vperm.append(k)
    return q, np.array(vperm)


def samples(model_ours_names, lower, upper, n, rng):
    out = []
    for _ in range(n):
        q = []
        for lo, hi in zip(lower, upper):
            if np.isfinite(lo) and np.isfinite(hi):
                q.append(rng.uniform(lo, hi))
            else:
                q.append(rng.uniform(-np.pi, np.pi))
        nv = len(q)
        out.append({"q": q, "v": list(rng.uniform(-2, 2, nv)), "a": list(rng.uniform(-5, 5, nv))})
    return out


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def compare(urdf, whole_body, n, seed, frames):
    rng = np.random.default_rng(seed)
    pm = pin_model(urdf, whole_body)
    pd = pm.createData()
    # Our joint order and limits come from the dump itself (one run with a neutral sample
    # to learn names, then the real run).
    probe = run_example("oracle_dump", {"urdf": urdf, "model": "whole_body" if whole_body else "arm",
                                        "frames": [], "samples": []})
    names = probe["joints"]
    lower, upper = [], []
    for nm in names:
        if nm.startswith("root_"):
            lower.append(-3.0); upper.append(3.0)
            continue
        jid = pm.getJointId(nm)
        jm = pm.joints[jid]
        if jm.nq == 2:
            lower.append(-np.inf); upper.append(np.inf)
        else:
            lower.append(pm.lowerPositionLimit[jm.idx_q]); upper.append(pm.upperPositionLimit[jm.idx_q])
    smp = samples(names, lower, upper, n, rng)
    res = run_example("oracle_dump", {"urdf": urdf, "model": "whole_body" if whole_body else "arm",
                                      "frames": frames, "samples": smp})["results"]
    worst = {}

    def check(key, ours, theirs):
        e = rel(ours, theirs)
        worst[key] = max(worst.get(key, 0.0), e)

    for s, r in zip(smp, res):
        q, perm = to_pin(pm, names, np.array(s["q"]))
        v_ours, a_ours = np.array(s["v"]), np.array(s["a"])
        v, a = v_ours[perm], a_ours[perm]
        # Our matrices, permuted into Pinocchio's velocity order.
        P = lambda m: np.asarray(m)[np.ix_(perm, perm)]
        pin.forwardKinematics(pm, pd, q, v)
        pin.updateFramePlacements(pm, pd)
        pin.computeJointJacobians(pm, pd, q)
        pin.computeJointJacobiansTimeVariation(pm, pd, q, v)
        for f in frames:
            fid = pm.getFrameId(f)
            check(f"placement[{f}]", r["frames"][f]["placement"], pd.oMf[fid].homogeneous)
            for tag, rf in (("local", pin.LOCAL), ("world", pin.WORLD), ("lwa", pin.LOCAL_WORLD_ALIGNED)):
                J = np.asarray(r["frames"][f][f"J_{tag}"])[:, perm]
                check(f"J_{tag}[{f}]", J, pin.getFrameJacobian(pm, pd, fid, rf))
                dJ = np.asarray(r["frames"][f][f"dJ_{tag}"])[:, perm]
                check(f"dJ_{tag}[{f}]", dJ, pin.getFrameJacobianTimeVariation(pm, pd, fid, rf))
                check(f"v_{tag}[{f}]", r["frames"][f][f"v_{tag}"], pin.getFrameVelocity(pm, pd, fid, rf).vector)
        M = pin.crba(pm, pd, q)
        M = np.triu(M) + np.triu(M, 1).T
        check("M", P(r["M"]), M)
        check("M(compute_all_terms)", P(r["all_M"]), M)
        C = pin.computeCoriolisMatrix(pm, pd, q, v)
        check("C", P(r["C"]), C)
        check("C(compute_all_terms)", P(r["all_C"]), C)
        check("C·v", np.asarray(r["Cv"])[perm], C @ v)
        g = pin.computeGeneralizedGravity(pm, pd, q)
        check("g", np.asarray(r["g"])[perm], g)
        check("g(compute_all_terms)", np.asarray(r["all_g"])[perm], g)
        check("rnea", np.asarray(r["rnea"])[perm], pin.rnea(pm, pd, q, v, a))
        # Forward dynamics (our CRBA + Cholesky) against Pinocchio's articulated-body algorithm,
        # under the sample's `a` taken as joint torques.
        check("forward dynamics (aba)", np.asarray(r["fd"])[perm], pin.aba(pm, pd, q, v, a))
        nle = pin.nonLinearEffects(pm, pd, q, v)
        check("nle", np.asarray(r["nle"])[perm], nle)
        check("nle(compute_all_terms)", np.asarray(r["all_nle"])[perm], nle)
    return worst


def report(worst):
    width = max(len(k) for k in worst)
    return "\n".join(f"{k:<{width}}  {v:.2e}" for k, v in sorted(worst.items()))


def test_arm_model_matches_pinocchio(urdf):
    worst = compare(urdf, whole_body=False, n=250, seed=7, frames=FRAMES)
    print("\narm model, worst relative error over 250 samples\n" + report(worst))
    bad = {k: v for k, v in worst.items() if v > RTOL}
    assert not bad, report(bad)


def test_whole_body_model_matches_pinocchio(urdf):
    worst = compare(urdf, whole_body=True, n=200, seed=11, frames=["tcp", "elbow", "base_link"])
    print("\nwhole-body model (planar root, 17 dof), worst relative error over 200 samples\n" + report(worst))
    bad = {k: v for k, v in worst.items() if v > RTOL}
    assert not bad, report(bad)
