"""Return map (cosim.studies.returnmap): Jacobian machinery, ERA, apexes, a test FMU with a known
map, one real trot, the ``quadcosim eig`` command."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from fmus.known_map import KNOWN_EIGENVALUES, known_matrix
from quadcosim.cosim.cli.main import main
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu
from quadcosim.cosim.studies.returnmap import (
    STATE_SCALES,
    ReturnMap,
    ReturnMapOptions,
    analyze,
    central_jacobian,
    choose_step,
    detect_apexes,
    era,
    spectral_radius,
    step_study,
)


def _sorted(ev: np.ndarray) -> np.ndarray:
    ev = np.asarray(ev)
    return ev[np.lexsort((-ev.imag, -np.abs(ev)))]


@pytest.fixture(scope="module")
def trot_fmus() -> dict[str, Path]:
    """The plant and Raibert controller FMUs of the trot system (built if stale)."""
    return {name: build_fmu(FMU_SPECS[name]) for name in ("plant", "raibert")}


# ------------------------------------------------------------------------------ machinery
def test_central_differences_and_step_study_recover_a_known_jacobian():
    a = known_matrix()

    def f(d):  # linear part A plus a cubic term: central differences err by O(eps^2)
        return a @ d + 50.0 * np.asarray(d) ** 3

    rows = step_study(f, (1e-1, 1e-2, 1e-3), STATE_SCALES)
    errors = [np.linalg.norm(r.jacobian - a) / np.linalg.norm(a) for r in rows]
    assert errors[0] > 100 * errors[1] > 1e4 * errors[2] * 0.5  # quadratic convergence
    best = rows[choose_step(rows)]
    assert best.eps <= 1e-2
    np.testing.assert_allclose(_sorted(np.linalg.eigvals(best.jacobian)),
                               _sorted(KNOWN_EIGENVALUES), atol=1e-4)
    assert spectral_radius(a) == pytest.approx(abs(0.8 + 0.3j))
    # shape (k, m) outputs give stacked Jacobians (Markov parameters)
    y = central_jacobian(lambda d: np.stack([a @ d, a @ a @ d]), np.full(6, 1e-3))
    np.testing.assert_allclose(y, [a, a @ a], atol=1e-9)


def test_era_finds_a_mode_the_six_states_do_not_hold():
    # 8 states, the map's six observed and perturbed; a slow hidden mode (0.9) couples in
    rng = np.random.default_rng(3)
    m = np.zeros((8, 8))
    m[:6, :6] = 0.3 * known_matrix()
    m[6, 6], m[7, 7] = 0.9, -0.5
    m[:6, 6:] = 0.2 * rng.normal(size=(6, 2))
    m[6:, :6] = 0.2 * rng.normal(size=(2, 6))
    b, c = np.eye(8)[:, :6], np.eye(8)[:6]
    markov = np.array([c @ np.linalg.matrix_power(m, k) @ b for k in range(1, 7)])
    assert spectral_radius(markov[0]) < 0.85  # the 6x6 Jacobian misses the slow mode
    r = era(markov, tolerance=1e-9)
    assert r.order == 8
    np.testing.assert_allclose(_sorted(r.eigenvalues), _sorted(np.linalg.eigvals(m)), atol=1e-8)
    d0 = rng.normal(size=6)
    np.testing.assert_allclose(r.predict(d0, 6), markov @ d0, atol=1e-10)


def test_apexes_are_interpolated_between_samples():
    t = np.arange(0.0, 1.0, 0.01)
    z = 0.4 + 0.02 * np.cos(2 * np.pi * (t - 0.123) / 0.25)
    vz = np.gradient(z, t, edge_order=2)
    air = z > 0.4
    states = np.outer(t, np.arange(1, 7))
    apexes = detect_apexes(t, z, vz, air, states)
    np.testing.assert_allclose([a.time for a in apexes], [0.123, 0.373, 0.623, 0.873],
                               atol=2e-4)
    np.testing.assert_allclose(apexes[0].state, 0.123 * np.arange(1, 7), atol=2e-4 * 6)
    assert all(abs(a.height - 0.42) < 1e-3 for a in apexes)


# ------------------------------------------------------------------------------ known map FMU
def test_known_return_map_through_the_master(map_system):
    opts = ReturnMapOptions(settle_time=1.0, eps=(1e-1, 1e-3), markov_strides=4,
                            check_strides=4, check_amplitudes=(1e-2,), era_tolerance=1e-9)
    res = analyze(load_system(map_system), opts)
    assert res.status == "ok", res.reason
    assert res.stride_period == pytest.approx(0.5, abs=1e-9)
    np.testing.assert_allclose(res.jacobian, known_matrix(), atol=1e-9)
    np.testing.assert_allclose(res.eigenvalues, _sorted(KNOWN_EIGENVALUES), atol=1e-9)
    assert res.spectral_radius == pytest.approx(abs(0.8 + 0.3j), abs=1e-9)
    assert all(r.change < 1e-8 for r in res.study[:-1])  # an exact linear map: steps agree
    # the map is closed in the six states: ERA sees the same modes and A^k predicts exactly
    np.testing.assert_allclose(res.realization.eigenvalues, res.eigenvalues, atol=1e-6)
    (check,) = res.checks
    assert np.max(check.decay_error()) < 1e-6
    assert np.max(check.decay_error(full=True)) < 1e-6
    assert res.runs == 2 * 12 + 12 + 1


def test_restored_snapshot_reproduces_the_map_bit_for_bit(map_system):
    with ReturnMap(load_system(map_system), ReturnMapOptions(settle_time=0.6,
                                                             check_strides=2)) as rm:
        apex = rm.settle()
        delta = np.array([1e-3, -2e-3, 1e-3, 0.0, 0.01, -0.01])
        first, again = rm.evaluate(delta), rm.evaluate(delta)
        np.testing.assert_array_equal(first, again)
        np.testing.assert_array_equal(rm.evaluate(np.zeros(6)), rm.reference[0].state)
        xs = np.array([0.01, -0.02, 0.003, -0.004, 0.05, -0.06])
        np.testing.assert_allclose(first, xs + known_matrix() @ (apex.state + delta - xs),
                                   atol=1e-12)


@pytest.mark.parametrize(("start", "why"), [("hop", "no apex"), ("fall_time", "fell")])
def test_no_trot_means_no_return_map(map_system, start, why):
    system = load_system(map_system)
    system.set_start(f"plant.{start}", 0.0 if start == "hop" else 0.6)
    res = analyze(system, ReturnMapOptions(settle_time=2.0, eps=(1e-3,)))
    assert res.status == "no_orbit"
    assert why in res.reason
    assert res.eigenvalues is None and res.to_dict()["spectral_radius"] is None


# ------------------------------------------------------------------------------ the real trot
def test_real_trot_has_a_stable_periodic_return_map(trot_fmus):
    opts = ReturnMapOptions(settle_time=3.0, eps=(1e-4,), markov_strides=0, check_strides=2,
                            check_amplitudes=(1e-4,))
    res = analyze(load_system("trot"), opts)
    assert res.status == "ok", res.reason
    assert 0.5 < res.stride_period < 0.8  # one stride = two flights of the trot
    assert 0.35 < res.apex_height < 0.45
    assert res.periodic
    assert 0.0 < res.spectral_radius < 1.0  # the trot in place is stable
    (check,) = res.checks
    # within a "tread" of the sampled map the first stride is the Jacobian itself
    assert check.decay_error()[0] < 1e-3
    assert res.runs == 12 + 1


# ------------------------------------------------------------------------------ the command
def test_eig_command_prints_json_and_writes_the_figure(map_system, tmp_path, capsys):
    rc = main(["eig", "--system", str(map_system), "--settle-time", "0.6", "--eps", "1e-2",
               "--markov-strides", "2", "--check-strides", "2", "--json", "--out",
               str(tmp_path)])
    assert rc == 0
    data = json.loads(capsys.readouterr().out)
    res = data["results"]["default gains"]
    ev = np.array([complex(*z) for z in res["eigenvalues"]])
    np.testing.assert_allclose(ev, _sorted(KNOWN_EIGENVALUES), atol=1e-9)
    assert res["frame"].startswith("velocities in the heading frame")
    assert (tmp_path / "eigenvalues.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "eig.json").read_text())["results"]


def test_eig_command_names_an_unknown_gain_set(trot_fmus, capsys):
    assert main(["eig", "--gains", "nosuch"]) == 1
    err = capsys.readouterr().err
    assert "--gains 'nosuch': no such gain set" in err and "empirical" in err
