"""``quadcosim bench``: what it reports (its interface), not how fast this machine is.

Speed is never asserted in a test (the numbers depend on the machine and its load); these
tests check that the benchmark measures what it says: real-time factors of every run, the
per-step breakdown of each variant, which controller ran (the C law through its binding, the C
FMU), the C Raibert step beside the plant's parts, and the accuracy guard.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from quadcosim.controller.c import binding
from quadcosim.cosim.paths import DEFAULT_FMU_DIR
from quadcosim.cosim.tools import accuracy_guard


def _bench(*args: str) -> dict:
    proc = subprocess.run([sys.executable, "-m", "quadcosim", "bench", "--json", *args],
                          capture_output=True, text=True, timeout=600)
    report = json.loads(proc.stdout)
    failed = [k for k, v in report.items() if k.startswith("accuracy guard (") and
              "split_touchdown" not in k and not v["passed"]]
    # exit status 1 exactly when a guard of the default plant failed, and it says which
    assert proc.returncode == (1 if failed else 0), proc.stderr
    for k in failed:
        assert k.split("(")[1].rstrip(")") in proc.stderr
    return report


@pytest.fixture(scope="module")
def report() -> dict:
    return _bench("--variant", "core", "--variant", "user", "--variant", "full", "--job", "trot",
                  "--stop-time", "0.4", "--runs", "2")


def test_each_variant_reports_every_run_and_its_breakdown(report):
    results = {r["variant"]: r for r in report["results"]}
    assert set(results) == {"core", "user", "full"}
    for r in results.values():
        assert r["job"] == "trot" and r["sim_time"] == 0.4 and r["step"] == 1e-3
        assert r["runs"] == 2 and len(r["rtf"]) == 2 and all(x > 0 for x in r["rtf"])
        assert min(r["rtf"]) <= r["rtf_median"] <= max(r["rtf"])
        assert len(r["baseline_ns"]) == 2 and all(0.0 < b < 1e4 for b in r["baseline_ns"])
        assert all(1.0 < b < 1e4 for b in r["baseline_tree_us"])  # a real Exudyn step
    assert set(results["core"]["cost_us"]) == {"plant", "controller", "loop"}
    full = results["full"]["cost_us"]
    assert {"plant.doStep", "plant.get", "plant.set", "controller.doStep", "controller.get",
            "controller.set", "record", "master"} <= set(full)
    assert all(v >= 0 for v in full.values())
    # the parts add up to the wall time of a step: 1e6 / RTF us per simulated ms
    per_step = 1e3 / results["full"]["rtf_median"]
    assert sum(full.values()) == pytest.approx(per_step, rel=0.35)


def test_the_user_variant_is_the_whole_run_normalized_to_a_40_us_tree_step(report):
    """`quadcosim run` as users run it: the parts (plant, controller, exchange, recording,
    master, metrics, setup and close) add up to the whole run's wall time per step; every
    RTF is also given at a 40 us tree step, from the baselines of its own process."""
    results = {r["variant"]: r for r in report["results"]}
    user = results["user"]["cost_us"]
    assert set(user) == {"plant.doStep", "controller.doStep", "exchange", "record", "master",
                         "metrics", "setup and close"}
    assert all(v >= 0 for v in user.values()) and user["metrics"] > 0
    runs = [1e3 / x for x in results["user"]["rtf"]]  # us per step of each run
    assert min(runs) * 0.8 <= sum(user.values()) <= max(runs) * 1.2
    assert results["user"]["controller"] == results["full"]["controller"]
    for r in results.values():
        tree = sum(r["baseline_tree_us"]) / 2
        assert r["rtf_normalized"] == pytest.approx(r["rtf_median"] * tree / 40.0)


def test_core_and_full_stack_run_the_c_law(report):
    """The core variant steps the C law through its binding, the full one the C FMU."""
    results = {r["variant"]: r for r in report["results"]}
    assert results["core"]["controller"] == f"C binding ({binding.library_path()})"
    assert results["full"]["controller"] == \
        f"C FMU ({DEFAULT_FMU_DIR / 'RaibertController.fmu'})"
    assert "exudyn" in report["machine"] and "numpy" in report["machine"]


def test_the_c_raibert_step_is_reported_beside_the_tree_step(report):
    parts = report["plant step breakdown (us)"]
    tree = parts["tree RK4 step with null force function"]
    in_c = parts["Raibert step in C (qc_law_run)"]
    assert 0.0 < in_c < tree  # ~1 us against ~50 us
    assert in_c < parts["Raibert step through the ctypes binding"]


def test_fmi_costs_and_overhead_are_reported(report):
    c = report["fmi_costs"]["trot"]
    assert 0.0 < c["get/set us"] < 50.0
    assert c["overhead us"] == pytest.approx(c["full us"] - c["core us"])
    assert c["overhead share"] == pytest.approx(c["overhead us"] / c["core us"])
    assert c["full us"] == pytest.approx(1e3 / next(
        r["rtf_median"] for r in report["results"] if r["variant"] == "full"))


def test_trot_guard_numbers(report):
    stand, trot = report.get("accuracy guard (stand)"), report["accuracy guard (trot)"]
    assert stand is None  # only the requested job is guarded
    assert trot["reference_inner_step"] == pytest.approx(trot["inner_step"] / 20)
    assert trot["compared_s"] == pytest.approx(accuracy_guard.GUARD_TIME)
    assert trot["passed"] == (trot["max_height_deviation_m"] < trot["tolerance_m"] == 1e-4)
    # the two trots take a decision one sample apart at least once in 2 s (re-synchronized)
    assert trot["resyncs"] >= 1 and 0.0 < trot["first_resync_s"] < accuracy_guard.GUARD_TIME
    # before that the two integrations agree to 1e-5 m, and over the whole 2 s the deviation
    # stays within the bound (5.6e-5 m at the default 1 ms inner step, README "Performance")
    assert 0.0 < trot["first_window_max_deviation_m"] < 1e-4
    assert trot["max_height_deviation_m"] >= trot["first_window_max_deviation_m"]
    assert trot["passed"]
    # the default plant splits inner steps at touchdowns; without, RK4 steps across the contact
    # damper's force jump and the trot leaves the bound (3.6e-4 m)
    unsplit = report["accuracy guard (trot, integrator.split_touchdown = false)"]
    assert not unsplit["passed"]
    assert unsplit["compared_s"] == pytest.approx(accuracy_guard.GUARD_TIME)
    assert trot["max_height_deviation_m"] < 0.5 * unsplit["max_height_deviation_m"]


def test_standing_guard_passes_over_the_whole_window():
    g = accuracy_guard.accuracy_guard(1e-3, ["stand"])["stand"]
    assert g["compared_s"] == pytest.approx(accuracy_guard.GUARD_TIME) and g["resyncs"] == 0
    assert g["passed"] and 1e-7 < g["max_height_deviation_m"] < 1e-4
