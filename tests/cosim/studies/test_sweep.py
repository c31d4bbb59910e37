"""Gain sweeps (cosim.studies.sweep) on a real Dask LocalCluster of 2 worker processes on loopback.

The evaluations use the QcMap test FMU (a known return map, 5 ms steps), so a point costs a
fraction of a second and its spectral radius is known: ``gain * |0.8 + 0.3j|``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from dask.distributed import Client, LocalCluster
from quadcosim.cosim.cli.main import main
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu
from quadcosim.cosim.studies.sweep import (
    LOCAL_DASHBOARD,
    RESULTS_FILE,
    HardExitPlugin,
    load_sweep,
    point_key,
    random_points,
    read_results,
    run_sweep,
)

RHO_A = abs(0.8 + 0.3j)  # spectral radius of the QcMap's matrix at gain 1



@pytest.fixture(scope="module")
def cluster():
    """A LocalCluster of 2 single-threaded worker processes on 127.0.0.1."""
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=LOCAL_DASHBOARD) as c, Client(c) as client:
        client.register_plugin(HardExitPlugin())
        yield c


def _sweep_file(tmp_path: Path, system: Path, gains, hops=(0.02,), method="grid",
                extra: str = "") -> Path:
    p = tmp_path / "qc.toml"
    p.write_text(f'''description = "known map"
system = "{system}"
method = "{method}"
objective = "spectral_radius"
{extra}
[returnmap]
settle_time = 0.6
eps = 1.0e-3
markov_strides = 0
[parameters]
"plant.gain" = {{ values = {list(gains)} }}
"plant.hop" = {{ values = {list(hops)} }}
''')
    return p


def test_sweep_on_two_workers_records_values_and_infeasible_points(cluster, map_system,
                                                                    tmp_path):
    spec = load_sweep(_sweep_file(tmp_path, map_system, (0.5, 1.0), (0.0, 0.02)))
    summary = run_sweep(spec, tmp_path / "out", scheduler=cluster.scheduler_address)
    assert summary.workers == 2
    assert (summary.evaluated, summary.skipped, summary.infeasible, summary.errors) == (4, 0, 2, 0)
    recs = [json.loads(line) for line in (tmp_path / "out" / RESULTS_FILE).read_text()
            .splitlines()]
    assert len(recs) == 4
    assert len({r["worker"] for r in recs}) == 2  # both worker processes evaluated points
    by = {(r["params"]["plant.gain"], r["params"]["plant.hop"]): r for r in recs}
    for g in (0.5, 1.0):
        assert by[g, 0.02]["status"] == "ok"
        assert by[g, 0.02]["objective"] == pytest.approx(g * RHO_A, abs=1e-9)
        assert by[g, 0.0]["status"] == "infeasible" and "no apex" in by[g, 0.0]["reason"]
        assert by[g, 0.0]["objective"] is None
    assert summary.best["params"] == {"plant.gain": 0.5, "plant.hop": 0.02}


def test_resume_skips_finished_points(cluster, map_system, tmp_path):
    out = tmp_path / "out"
    first = run_sweep(load_sweep(_sweep_file(tmp_path, map_system, (0.5, 1.0))), out,
                      scheduler=cluster.scheduler_address)
    assert first.evaluated == 2
    with open(out / RESULTS_FILE, "a") as f:  # a write cut off by an interruption
        f.write('{"key": "{\\"plant.gain\\": 2.0')
    again = run_sweep(load_sweep(_sweep_file(tmp_path, map_system, (0.5, 1.0, 1.2))), out,
                      scheduler=cluster.scheduler_address)
    assert (again.evaluated, again.skipped) == (1, 2)
    assert again.records[0]["params"]["plant.gain"] == 1.2
    assert again.best["objective"] == pytest.approx(0.5 * RHO_A)  # found in the table
    # another set-up (other returnmap options) does not reuse the records
    other = load_sweep(_sweep_file(tmp_path, map_system, (0.5,)).with_name("qc.toml"))
    other.returnmap["settle_time"] = 1.1
    assert read_results(out / RESULTS_FILE, other.signature()) == {}
    done = read_results(out / RESULTS_FILE, again.records[0]["signature"])
    assert point_key({"plant.hop": 0.02, "plant.gain": 1.2}) in done


def test_refine_minimizes_and_replays_its_generations(cluster, map_system, tmp_path):
    extra = "samples = 4\ngenerations = 3\nseed = 5"
    path = tmp_path / "refine.toml"
    path.write_text(f'''system = "{map_system}"
method = "refine"
objective = "spectral_radius"
{extra}
[returnmap]
settle_time = 0.6
eps = 1.0e-3
markov_strides = 0
[parameters]
"plant.gain" = {{ min = 0.2, max = 1.2, start = 1.0 }}
''')
    out = tmp_path / "out"
    first = run_sweep(load_sweep(path), out, scheduler=cluster.scheduler_address)
    assert first.evaluated == 12 - first.skipped
    assert first.best["objective"] < 1.0 * RHO_A  # better than the start
    again = run_sweep(load_sweep(path), out, scheduler=cluster.scheduler_address)
    assert again.evaluated == 0 and again.best == first.best


def test_sweep_command_on_its_own_local_cluster(map_system, tmp_path, capsys):
    rc = main(["sweep", str(_sweep_file(tmp_path, map_system, (0.8,))), "--out",
               str(tmp_path / "o"), "--workers", "2", "--json"])
    assert rc == 0
    s = json.loads(capsys.readouterr().out)
    assert s["workers"] == 2 and s["evaluated"] == 1
    assert math.isclose(s["best"]["objective"], 0.8 * RHO_A, abs_tol=1e-9)


@pytest.fixture(scope="module")
def controller_fmu() -> Path:
    return build_fmu(FMU_SPECS["raibert"])


@pytest.mark.parametrize(("text", "message"), [
    ("method = 'annealing'\n[parameters]\nk_pitch = { values = [1.0] }",
     "method = 'annealing': expected one of grid, random, refine"),
    ("[parameters]\nk_pich = { values = [1.0] }",
     "parameters.k_pich: unknown gain 'k_pich' of gain set 'tuned'; known: k_pitch"),
    ("gain_set = 'best'\n[parameters]\nk_pitch = { values = [1.0] }",
     "gain_set = 'best': no such gain set"),
    ("method = 'random'\n[parameters]\nk_pitch = { min = 5.0 }", "needs min and max"),
    ("[parameters]\nk_pitch = { values = ['a'] }", "parameters.k_pitch.values[0] = 'a'"),
    ("objective = 'speed'\n[parameters]\nk_pitch = { values = [1.0] }", "metric 'speed'"),
    ("[parameters]\n'controller.gains.tuned.k_pitchh' = { values = [1.0] }",
     "has no variable 'gains.tuned.k_pitchh'; did you mean gains.tuned.k_pitch"),
    ("[returnmap]\neps = -1.0\n[parameters]\nk_pitch = { values = [1.0] }",
     "[returnmap] eps = (-1.0,)"),
])
def test_bad_sweep_files_name_file_key_and_value(controller_fmu, tmp_path, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text + "\n")
    with pytest.raises(ConfigError) as err:
        load_sweep(p)
    assert str(p) in str(err.value)
    assert message in str(err.value)


def test_random_points_are_seeded_and_in_range(controller_fmu, tmp_path):
    p = tmp_path / "r.toml"
    p.write_text("method = 'random'\nsamples = 5\nseed = 3\n[parameters]\n"
                 "k_pitch = { min = 10.0, max = 1000.0, scale = 'log' }\n"
                 "d_roll = { min = 1.0, max = 2.0 }\n")
    a, b = random_points(load_sweep(p)), random_points(load_sweep(p))
    assert a == b and len(a) == 5
    k = np.array([x["k_pitch"] for x in a])
    assert ((k >= 10) & (k <= 1000)).all() and all(1 <= x["d_roll"] <= 2 for x in a)
