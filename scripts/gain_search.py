#!/usr/bin/env python3
"""Search the platform velocity PI's gains (Eq. (8)) on the simulated chair, to answer the
question the paper's gain schedule raises: do the best gains differ between the slow and the
fast end of the operating range, and does a schedule beat the best fixed gains on Fig. 5's
sinusoids?

  scripts/gain_search.py [--jobs 2] [--edan target/release/edan]

Three parts, each a set of `edan sim run --json --no-record` runs of scenarios written to a
temporary directory (the user's 3D input as in assets/scenarios/velocity_tracking.toml):
  1. local tuning at the design points: small sinusoids (±0.05 normalized forward, ±0.3
     angular) around a slow (0.15 m/s) and a fast (0.8 m/s) forward speed, a grid over forward kp/ki
     (angular fixed) and over angular kp/ki (forward fixed), the gains equal at both ends;
  2. Fig. 5's full-range sinusoids with the schedule designed from part 1 (best gains at each
     design point), with the best fixed gains of part 1, with assets/edan.toml's schedule, and
     with the best fixed gains found by the same grid on these full-range references;
  3. a table of RMS errors (ground truth against command, after the 3 s warm-up).
Takes about 7 minutes on two cores. Results are recorded in BENCHMARKS.md.
"""
import argparse, concurrent.futures as cf, itertools, json, os, subprocess, tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCENE = os.path.join(ROOT, "assets", "scenes", "open_floor.toml")
# Normalized forward inputs: manual-base maps u to 0.8 (u − 0.1)/0.9 m/s, so the design points
# of [control.velocity] (v_min 0.15 m/s; v_max 0.85 m/s is beyond the 0.8 m/s manual limit)
# sit at u = 0.27 and u = 0.95 (±0.05), and the full-range references at 0.634 ± 0.366
# (0.15-0.80 m/s) with ±0.55 on the angular axis (±0.4 rad/s), the range of
# crates/edan-control/tests/fig5_tracking.rs (velocity_tracking.toml spans 0.20-0.73 m/s).
SLOW, FAST, FULL = 0.27, 0.95, (0.634, 0.366)


def scenario(offset, amp_v, amp_w, low, high, duration):
    def gains(name, g):
        return f"[control.velocity.{name}]\nkp = [{g[0]}, {g[2]}]\nki = [{g[1]}, {g[3]}]\n"
    return (
        f'name = "gain_search"\nscene = "{SCENE}"\nduration = {duration}\nmeasure_from = 3.0\n'
        '[[script]]\nat = 0.2\nmode = "manual-base"\n'
        f"[[sine]]\nfrom = 0.5\nto = {duration}\noffset = [{offset}, 0.0, 0.0]\n"
        f"amplitude = [{amp_v}, {amp_w}, 0.0]\nperiod = 10.47\n" + gains("low", low) + gains("high", high)
    )


def run(edan, tmp, tag, text):
    path = os.path.join(tmp, tag + ".toml")
    with open(path, "w") as f:
        f.write(text)
    out = subprocess.run([edan, "sim", "run", path, "--json", "--no-record"], capture_output=True, text=True)
    try:
        m = json.loads(out.stdout)["metrics"]
    except ValueError:
        raise SystemExit(f"{tag}: edan sim run failed: {out.stderr.strip()[-400:]}")
    return m["velocity_rms_forward"], m["velocity_rms_angular"], m["fault"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--edan", default=os.path.join(ROOT, "target", "release", "edan"))
    a = ap.parse_args()
    fwd_grid = list(itertools.product([1, 1.5, 2.5, 4, 6], [8, 12, 20, 30, 45]))
    yaw_grid = list(itertools.product([3, 6, 10, 15, 25], [10, 20, 45, 90]))
    fwd_hold, yaw_hold = (6, 30), (2.5, 20)
    with tempfile.TemporaryDirectory() as tmp, cf.ThreadPoolExecutor(a.jobs) as ex:
        best = {}
        for name, offset in [("slow", SLOW), ("fast", FAST)]:
            jobs = {}
            for fk, fi in fwd_grid:
                g = (fk, fi) + fwd_hold
                jobs[("fwd", g)] = ex.submit(run, a.edan, tmp, f"{name}_f_{fk}_{fi}", scenario(offset, 0.05, 0.3, g, g, 14.0))
            for yk, yi in yaw_grid:
                g = yaw_hold + (yk, yi)
                jobs[("yaw", g)] = ex.submit(run, a.edan, tmp, f"{name}_y_{yk}_{yi}", scenario(offset, 0.05, 0.3, g, g, 14.0))
            res = {k: f.result() for k, f in jobs.items()}
            ok = {k: v for k, v in res.items() if v[2] == 0}
            bf = min((k for k in ok if k[0] == "fwd"), key=lambda k: ok[k][0])
            by = min((k for k in ok if k[0] == "yaw"), key=lambda k: ok[k][1])
            unstable = sorted(k[1][:2] if k[0] == "fwd" else k[1][2:] for k, v in res.items() if v[0] > 0.01 or v[1] > 0.02)
            print(f"{name} design point (input {offset}): best forward kp/ki {bf[1][:2]} -> {ok[bf][0]:.5f} m/s; "
                  f"best angular kp/ki {by[1][2:]} -> {ok[by][1]:.5f} rad/s; diverging: {unstable}", flush=True)
            best[name] = (bf[1][0], bf[1][1], by[1][2], by[1][3])
            best[name + "_res"] = res
        # The best fixed gains: the grid point that is best summed over both design points.
        def summed(axis):
            keys = [k for k in best["slow_res"] if k[0] == axis]
            i = 0 if axis == "fwd" else 1
            score = lambda k: max(best["slow_res"][k][i], 1e-9) + max(best["fast_res"][k][i], 1e-9) + (1.0 if best["slow_res"][k][2] or best["fast_res"][k][2] else 0.0)
            return min(keys, key=score)[1]
        f_fixed, y_fixed = summed("fwd"), summed("yaw")
        fixed = (f_fixed[0], f_fixed[1], y_fixed[2], y_fixed[3])
        cases = {
            "schedule designed at the two design points": (best["slow"], best["fast"]),
            "best fixed gains (both design points)": (fixed, fixed),
        }
        # assets/edan.toml's schedule, read off the file (no toml module needed for four lines).
        txt = open(os.path.join(ROOT, "assets", "edan.toml")).read().split("[control.velocity.low]")[1]
        def arr(section, key):
            line = [l for l in section.splitlines() if l.strip().startswith(key)][0]
            return [float(x) for x in line.split("[")[1].split("]")[0].split(",")]
        lo_s, hi_s = txt.split("[control.velocity.high]")[0], txt.split("[control.velocity.high]")[1]
        lo = (arr(lo_s, "kp")[0], arr(lo_s, "ki")[0], arr(lo_s, "kp")[1], arr(lo_s, "ki")[1])
        hi = (arr(hi_s, "kp")[0], arr(hi_s, "ki")[0], arr(hi_s, "kp")[1], arr(hi_s, "ki")[1])
        cases["assets/edan.toml schedule"] = (lo, hi)
        # The best fixed gains on Fig. 5's own references: the grid again, on the full-range
        # sinusoids (each axis searched with the other at the fixed pair above).
        full = {}
        for fk, fi in fwd_grid:
            g = (fk, fi, fixed[2], fixed[3])
            full[("fwd", g)] = ex.submit(run, a.edan, tmp, f"fullgrid_f_{fk}_{fi}", scenario(FULL[0], FULL[1], 0.55, g, g, 24.0))
        for yk, yi in yaw_grid:
            g = (fixed[0], fixed[1], yk, yi)
            full[("yaw", g)] = ex.submit(run, a.edan, tmp, f"fullgrid_y_{yk}_{yi}", scenario(FULL[0], FULL[1], 0.55, g, g, 24.0))
        full = {k: f.result() for k, f in full.items()}
        ok = {k: v for k, v in full.items() if v[2] == 0}
        bf = min((k for k in ok if k[0] == "fwd"), key=lambda k: ok[k][0])[1]
        by = min((k for k in ok if k[0] == "yaw"), key=lambda k: ok[k][1])[1]
        best_full = (bf[0], bf[1], by[2], by[3])
        cases["best fixed gains on these references (grid)"] = (best_full, best_full)
        futs = {n: ex.submit(run, a.edan, tmp, f"full_{i}", scenario(FULL[0], FULL[1], 0.55, l, h, 24.0)) for i, (n, (l, h)) in enumerate(cases.items())}
        print("\nFig. 5 sinusoids (kp/ki as forward kp, ki, angular kp, ki at the low | high design point):")
        print("| gains | low | high | RMS forward (m/s) | RMS angular (rad/s) | fault |\n|---|---|---|---|---|---|")
        for n, f in futs.items():
            l, h = cases[n]
            v, w, fault = f.result()
            print(f"| {n} | {l} | {h} | {v:.5f} | {w:.5f} | {int(fault)} |")


if __name__ == "__main__":
    main()
