"""Connections, the coupling delay of each scheme, feedthrough and the checks before step one."""

from __future__ import annotations

import numpy as np
import pytest
from quadcosim.cosim.config.system import system_from_dict
from quadcosim.cosim.errors import ConfigError, ContractError, CosimError
from quadcosim.cosim.master.core import Master

H = 0.1


def run_collect(cfg, names):
    """Run to the end; ``{(unit, var): array over n}`` of the requested outputs."""
    with Master(cfg) as m:
        m.initialize()
        rows = []

        def snap():
            row = []
            for unit, var in names:
                for port in m.out_ports[unit].values():
                    if var in port.names:
                        row.append(float(port.values[port.names.index(var)]))
            rows.append(row)

        snap()
        while m.n < m.n_steps:
            m.step()
            snap()
    data = np.array(rows)
    return {k: data[:, i] for i, k in enumerate(names)}


def lin_echo(fmus, scheme="jacobi", order=(), **extra):
    return system_from_dict({
        "stop_time": 1.0, "step": H, "scheme": scheme, "order": list(order),
        "units": {"lin": {"fmu": str(fmus["linear"])}, "echo": {"fmu": str(fmus["echo"])}},
        "connections": [{"from": "lin.y", "to": "echo.u"}], **extra})


def test_jacobi_delays_a_unit_without_feedthrough_by_one_step(test_fmus):
    d = run_collect(lin_echo(test_fmus), [("lin", "y"), ("echo", "held"), ("echo", "direct")])
    y, held, direct = d[("lin", "y")], d[("echo", "held")], d[("echo", "direct")]
    assert held[0] == -1.0  # its start value: no step taken yet
    np.testing.assert_array_equal(held[1:], y[:-1])  # held(t_n) = y(t_{n-1}): delay h
    assert not np.allclose(held[1:], y[1:])
    # a direct-feedthrough output follows its input at the same communication point
    np.testing.assert_allclose(direct, 2.0 * y, rtol=1e-15)


@pytest.mark.parametrize(("order", "delay"), [(("lin", "echo"), 0), (("echo", "lin"), 1)])
def test_gauss_seidel_delay_depends_on_order(test_fmus, order, delay):
    d = run_collect(lin_echo(test_fmus, "gauss-seidel", order), [("lin", "y"), ("echo", "held")])
    y, held = d[("lin", "y")], d[("echo", "held")]
    if delay == 0:
        np.testing.assert_array_equal(held[1:], y[1:])
    else:
        np.testing.assert_array_equal(held[1:], y[:-1])


def two_echoes(fmus, connections, start=None):
    return system_from_dict({
        "stop_time": 0.5, "step": H, "auto_connect": False,
        "units": {"e1": {"fmu": str(fmus["echo"]), "start": start or {}},
                  "e2": {"fmu": str(fmus["echo"])}},
        "connections": [{"from": a, "to": b} for a, b in connections]})


def test_integer_feedthrough_chain_and_boolean_delay(test_fmus):
    cfg = two_echoes(test_fmus, [("e1.count_out", "e2.count_in"), ("e1.flag_out", "e2.flag_in")],
                     start={"flag_in": True, "count_in": 5})
    d = run_collect(cfg, [("e1", "count_out"), ("e2", "count_out"), ("e1", "flag_out"),
                          ("e2", "flag_out")])
    np.testing.assert_array_equal(d[("e1", "count_out")], 6)  # 5 + 1
    np.testing.assert_array_equal(d[("e2", "count_out")], 7)  # (5 + 1) + 1, same point
    np.testing.assert_array_equal(d[("e1", "flag_out")], [0, 1, 1, 1, 1, 1])
    np.testing.assert_array_equal(d[("e2", "flag_out")], [0, 0, 1, 1, 1, 1])


def test_algebraic_loop_without_fixed_point_is_reported(test_fmus):
    cfg = two_echoes(test_fmus, [("e1.count_out", "e2.count_in"), ("e2.count_out", "e1.count_in")])
    with Master(cfg) as m:
        m.check()
        assert m.units["e1"].feedthrough()
        assert any("algebraic loop through the feedthrough of e1, e2" in n for n in m.notes)
        with pytest.raises(CosimError, match=r"initialization: the inputs of e1, e2 did not "
                                             r"settle after 100 Gauss-Seidel sweeps.*"
                                             r"e\d\.count_in \(\d+ -> \d+\)"):
            m.initialize()
    assert all(u.state == "freed" for u in m.units.values())


@pytest.mark.parametrize(("conn", "match"), [
    (("lin.y", "echo.count_in"), r"type mismatch, lin\.y is Real but echo\.count_in is Integer"),
    (("lin.y", "echo.held"), r"echo\.held has causality 'output'; the target of a connection "
                             r"must be an input"),
    (("lin.u", "echo.u"), r"lin\.u has causality 'input'; the source of a connection must be an "
                          r"output"),
    (("lin.why", "echo.u"), r"unit 'lin' \(QcLinear\.fmu\) has no variable 'why'; did you mean y"),
])
def test_connection_checks_name_unit_and_variable(test_fmus, conn, match):
    cfg = system_from_dict({
        "units": {"lin": {"fmu": str(test_fmus["linear"])},
                  "echo": {"fmu": str(test_fmus["echo"])}},
        "connections": [{"from": conn[0], "to": conn[1]}]})
    with Master(cfg) as m, pytest.raises(ConfigError, match=match):
        m.check()


def test_input_driven_twice(test_fmus):
    cfg = system_from_dict({
        "units": {"a": {"fmu": str(test_fmus["linear"])}, "b": {"fmu": str(test_fmus["linear"])},
                  "echo": {"fmu": str(test_fmus["echo"])}},
        "connections": [{"from": "a.y", "to": "echo.u"}, {"from": "b.y", "to": "echo.u"}]})
    with Master(cfg) as m, pytest.raises(ConfigError, match=r"input echo\.u is driven twice"):
        m.check()


def test_ambiguous_auto_connection(plant_fmu, test_fmus):
    cfg = system_from_dict({"units": {
        "p1": {"fmu": str(plant_fmu)}, "p2": {"fmu": str(plant_fmu)},
        "controller": {"fmu": str(test_fmus["stand_pd"]), "role": "controller"}}})
    with Master(cfg) as m, pytest.raises(ConfigError, match=r"input controller\.q\[1\] would be "
                                                          r"connected to the same-named output "
                                                          r"of 2 units \(p1, p2\)"):
        m.check()


def plant_and(fmus_path, plant_fmu, **start):
    return system_from_dict({"step": 1e-3, "units": {
        "plant": {"fmu": str(plant_fmu), "role": "plant"},
        "controller": {"fmu": str(fmus_path), "role": "controller", "start": start}}})


def test_contract_rejects_controller_missing_variables(plant_fmu, test_fmus):
    with Master(plant_and(test_fmus["blind"], plant_fmu)) as m, \
            pytest.raises(ContractError) as info:
        m.check()
    msg = str(info.value)
    assert "unit 'controller' (QcBlindController.fmu) does not meet the controller contract" in msg
    assert "missing: dq[1..18] (Real input); contact[1..4] (Boolean input)" in msg
    assert "it offers inputs: q[1..18]; outputs: T[1..12]" in msg


def test_plant_contract_inputs_must_be_driven(plant_fmu, test_fmus):
    cfg = system_from_dict({"units": {"plant": {"fmu": str(plant_fmu), "role": "plant"},
                                      "lin": {"fmu": str(test_fmus["linear"])}}})
    with Master(cfg) as m, pytest.raises(ContractError, match=r"unit 'plant' \(plant\): contract "
                                                              r"input\(s\) T\[1\.\.12\] are "
                                                              r"driven by no connection"):
        m.check()


def test_optional_plant_inputs_stay_at_start_values_and_say_so(plant_fmu, test_fmus):
    with Master(plant_and(test_fmus["stand_pd"], plant_fmu)) as m:
        notes = m.check()
    assert len(m.connections) == 12 + 18 + 18 + 4
    note = next(n for n in notes if n.startswith("unit 'plant': input(s) "))
    assert "F_ext[1..3], M_ext[1..3]" in note and "not connected and stay at their start " \
        "values" in note and "T[" not in note


def test_sample_period_must_be_a_multiple_of_the_step(plant_fmu, test_fmus):
    with Master(plant_and(test_fmus["stand_pd"], plant_fmu, Ts=0.0025)) as m, \
            pytest.raises(ConfigError, match=r"unit 'controller': sample period Ts = 0\.0025 s "
                                             r"is not an integer multiple of the communication "
                                             r"step h = 0\.001 s"):
        m.check()
    with Master(plant_and(test_fmus["stand_pd"], plant_fmu, Ts=0.004)) as m:
        m.check()  # 4 h: accepted


def test_plant_must_accept_the_step(plant_fmu, test_fmus):
    cfg = plant_and(test_fmus["stand_pd"], plant_fmu, Ts=0.003)
    with Master(cfg, step=1.5e-3) as m, \
            pytest.raises(ConfigError, match=r"unit 'plant': the communication step h = 0\.0015 s "
                                             r"is not an integer multiple of its "
                                             r"integrator\.inner_step = 0\.001 s"):
        m.check()
    with Master(cfg, step=3e-3, stop_time=3.0) as m:
        notes = m.check()
    assert any("DefaultExperiment stepSize is 0.001 s, the run uses h = 0.003 s" in n
               for n in notes)


def test_unknown_scheme(test_fmus):
    with pytest.raises(ConfigError, match="unknown coupling scheme 'leapfrog'; known: jacobi, "
                                          "gauss-seidel"):
        Master(lin_echo(test_fmus, "leapfrog"))
