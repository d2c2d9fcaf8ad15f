"""Sweeps beyond one process: a sweep's variation and the scene's keys from Python, and the
variations of a sweep mapped over a Dask cluster (here a local one, two worker processes)
giving the CLI sweep's per-run results."""
import json
import math
import subprocess

import pytest

import edan_wbc as edan
from conftest import ROOT, edan_binary

DOOR = ROOT / "assets/scenarios/door.toml"
SHORT = ROOT / "assets/scenarios/following.toml"


def test_scene_keys_change_the_world_and_unknown_ones_are_refused():
    base = edan.run_scenario(str(SHORT), overrides={"scenario.duration": 5.0})
    slick = edan.run_scenario(str(SHORT), overrides={"scenario.duration": 5.0, "scene.tyres.rolling_radius_scale": 0.95})
    assert base["variation"] is None
    assert slick["metrics"] != base["metrics"], "a smaller true tyre radius changes the run"
    with pytest.raises(ValueError, match="colour"):
        edan.run_scenario(str(SHORT), overrides={"scene.door.colour": 1.0})
    with pytest.raises(ValueError, match="tyres"):
        edan.run_scenario(str(SHORT), overrides={"scene.tyres": 1.0})
    with pytest.raises(ValueError, match="closer_share"):
        edan.run_scenario(str(DOOR), variation=(0, 1), closer_share=2.0)


def _run(i):
    return edan.run_scenario(str(DOOR), variation=(i, 5))


def _same(cli_row, res):
    assert res["variation"]["index"] == cli_row["index"]
    assert res["variation"]["seed"] == cli_row["seed"] == res["seed"]
    assert res["variation"]["shift"] == cli_row["shift"]
    assert res["passed"] == cli_row["passed"]
    for k, v in cli_row["metrics"].items():
        if v is None:
            assert math.isnan(res["metrics"][k]), k
        else:
            assert res["metrics"][k] == v, (cli_row["index"], k)


def test_a_sweep_on_a_dask_cluster_gives_the_cli_sweeps_runs():
    distributed = pytest.importorskip("distributed")
    cli = json.loads(subprocess.run([edan_binary(), "sweep", "--runs", "2", "--seed", "5", "--json"],
                                    capture_output=True, text=True, cwd=ROOT).stdout)
    rows = {r["index"]: r for r in cli["results"]}
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        results = client.gather(client.map(_run, [0, 1]))
    assert len(results) == 2
    for res in results:
        _same(rows[res["variation"]["index"]], res)
