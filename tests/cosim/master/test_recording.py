"""What a run records: any variable on request, under column names no other unit changes.

* ``--record`` / ``[output] record`` take outputs, locals and parameters of any unit (patterns
  too); the strict FMU's local ``energy`` appears only on request, with the right numbers, and
  reading it makes no illegal call; unknown names are refused naming the unit and the closest
  names;
* the column-naming rule: bare FMI names, ``unit.name`` where a unit of higher precedence
  (plant, controller, then file order; or ``[output] short_names``) has the name: adding a
  unit never renames a column;
* ``strings.csv`` has its time as a number; ``quadcosim info RUN`` lists every column.
"""

from __future__ import annotations

import csv
import subprocess
import sys

import numpy as np
import pytest
from fmpy.util import read_csv
from fmus.qc_strict import TRACE_ENV, illegal_calls
from quadcosim.cosim.config.system import system_from_dict
from quadcosim.cosim.errors import ConfigError
from quadcosim.cosim.master.core import Master
from quadcosim.cosim.master.exchange import column_names
from quadcosim.cosim.paths import ROOT
from quadcosim.cosim.run.runner import RunRequest, run

H = 0.01


@pytest.fixture
def trace(tmp_path, monkeypatch):
    path = tmp_path / "strict-trace.txt"
    monkeypatch.setenv(TRACE_ENV, str(path))
    return path


def strict_system(strict_fmus, names=("a", "b"), **output) -> dict:
    units = {n: {"fmu": str(strict_fmus["QcStrictDelayed"]), "start": {"u": 2.0 + k}}
             for k, n in enumerate(names)}
    return {"auto_connect": False, "stop_time": 0.1, "step": H, "units": units,
            "output": output}


def columns_of(cfg: dict) -> list[str]:
    with Master(system_from_dict(cfg)) as m:
        m.initialize()
        return m.record_layout()[0]


def test_column_names_follow_one_rule():
    blocks = [("plant", ["q[1]", "time"]), ("controller", ["T[1]", "q[1]"]), ("x", ["T[1]"])]
    assert column_names(blocks, ["plant", "controller", "x"]) == [
        "q[1]", "plant.time", "T[1]", "controller.q[1]", "x.T[1]"]
    # a unit added later renames nothing of the others
    more = [*blocks, ("y", ["q[1]", "z"])]
    assert column_names(more, ["plant", "controller", "x", "y"])[:5] == column_names(
        blocks, ["plant", "controller", "x"])
    assert column_names(blocks, ["controller"]) == [
        "plant.q[1]", "plant.time", "T[1]", "q[1]", "x.T[1]"]


def test_adding_a_unit_keeps_every_column_name(strict_fmus, trace):
    two = columns_of(strict_system(strict_fmus, ("a", "b")))
    three = columns_of(strict_system(strict_fmus, ("a", "b", "c")))
    assert three[:len(two)] == two
    assert "x" in two and "b.x" in two and "c.x" in three
    short = columns_of(strict_system(strict_fmus, ("a", "b"), short_names=["b"]))
    assert "a.x" in short and "x" in short and short.index("a.x") < short.index("x")
    assert illegal_calls(trace) == []


def test_a_local_is_recorded_only_on_request(strict_fmus, trace, tmp_path):
    cfg = strict_system(strict_fmus, ("a",))
    plain = run(RunRequest(system_from_dict(cfg), plots=False, out_dir=tmp_path / "plain"))
    assert "energy" not in read_csv(plain.run_dir / "results.csv").dtype.names
    cfg["output"] = {"record": ["a.energy", "gain", "a.y*"]}
    rec = run(RunRequest(system_from_dict(cfg), plots=False, out_dir=tmp_path / "rec"))
    r = read_csv(rec.run_dir / "results.csv")
    names = r.dtype.names
    # the default set first, then what was asked for that it lacks, in model order (y, yd
    # are outputs already)
    assert names[-2:] == ("gain", "energy") and names.count("y") == 1
    # energy = integral of u^2 with u = 2: 4 t; gain: its start value
    np.testing.assert_allclose(r["energy"], 4.0 * r["time"], rtol=1e-12, atol=1e-15)
    assert (r["gain"] == 1.0).all()
    assert illegal_calls(trace) == []  # read after initialization only
    table = {c["column"]: c for c in rec.summary["columns"]}
    assert table["energy"] == {"column": "energy", "file": "results", "unit": "a",
                               "variable": "energy", "type": "Real", "causality": "local"}
    assert table["ys"]["file"] == "strings"
    cfg["output"] = {"record": ["a.energy"], "record_default": False}
    only = run(RunRequest(system_from_dict(cfg), plots=False, out_dir=tmp_path / "only"))
    assert read_csv(only.run_dir / "results.csv").dtype.names == ("time", "energy")


def test_unknown_record_names_are_refused_with_the_closest(strict_fmus):
    for pattern, message in [
            ("a.energi", r"record 'a.energi': no variable of unit 'a' matches; closest: "
                         r"a.energy"),
            ("nothing*", r"record 'nothing\*': no variable of any unit matches"),
            ("b.x", r"record 'b.x': no variable of any unit matches")]:
        cfg = strict_system(strict_fmus, ("a",), record=[pattern])
        with pytest.raises(ConfigError, match=message), Master(system_from_dict(cfg)) as m:
            m.check()


def test_strings_csv_time_is_a_number_and_info_lists_the_columns(strict_fmus, trace,
                                                                  tmp_path):
    cfg = strict_system(strict_fmus, ("a",))
    cfg["units"]["a"]["start"]["us"] = 'say "hi", 1'
    result = run(RunRequest(system_from_dict(cfg), plots=False, out_dir=tmp_path / "run"))
    lines = (result.run_dir / "strings.csv").read_text().splitlines()
    assert lines[0] == '"time","ys","us"'  # outputs, then unconnected inputs
    assert lines[2].startswith("0.01,")
    times = np.loadtxt(result.run_dir / "strings.csv", delimiter=",", skiprows=1, usecols=0)
    assert times.tolist() == read_csv(result.run_dir / "results.csv")["time"].tolist()
    with open(result.run_dir / "strings.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["time", "ys", "us"] and rows[1][1:] == ['qc:say "hi", 1', 'say "hi", 1']
    p = subprocess.run([sys.executable, "-m", "quadcosim", "info", str(result.run_dir)], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    out = p.stdout.splitlines()
    assert out[1].strip().startswith("results.csv: time, then ")
    assert any(line.split()[:3] == ["x", "a.x", "(Real,"] for line in out)
    assert any(line.split()[:2] == ["ye", "a.ye"] and "{1: off, 2: on, 3: auto}" in line
               for line in out), out
    assert out[-3].strip() == "strings.csv: time, then 2 column(s)"
