"""Every C law of controller/c/ in our shell (cosim.export.c_unit.LAWS): its FMUs pass FMPy's
validation (FMI 2.0 and 3.0) and give the Python FMU's outputs, torques and diagnostics, bit
for bit through fmpy.simulate_fmu with the same input signals (contact switching, so the laws'
phases change)."""

from __future__ import annotations

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cosim.export.builder import FMU_SPECS, build_fmu
from cosim.export.c_unit import LAWS
from cosim.paths import DEFAULT_FMU3_DIR, DEFAULT_FMU_DIR

PYTHON_UNIT = {"StandPD": "standpd", "RaibertController": "raibert",
               "HopperController": "hopper"}
STANDS = {"RaibertController": [0, 0, 0.38, 0, 0, 0] + [0, -0.6, 1.2] * 4,
          "HopperController": [0, 0.40, 0, -0.6, 1.2],
          "StandPD": [0, 0, 0.38, 0, 0, 0] + [0, -0.6, 1.2] * 4}
H = 1e-3


def _present(model: str) -> str:
    if not LAWS[model].source.is_file():
        pytest.skip(f"{LAWS[model].source} is not there yet")
    return model


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
@pytest.mark.parametrize("model", sorted(LAWS))
def test_every_law_validates(cfmu, model, fmi_version):
    assert validate_fmu(str(cfmu(_present(model), fmi_version))) == []


def _signals(md, model: str, n: int, arrays: bool) -> np.ndarray:
    stand = STANDS[model]
    t = H * np.arange(n)
    nq = len(stand)
    q = np.array(stand) + 0.02 * np.sin(7 * t[:, None] + np.arange(nq))
    dq = 0.1 * np.cos(5 * t[:, None] + np.arange(nq))
    if arrays:  # FMPy 0.3: Float64 arrays of one size, no Boolean arrays (see test_cunit_standpd)
        sig = np.zeros(n, dtype=[("time", float), ("q", float, (nq,)), ("dq", float, (nq,))])
        sig["q"], sig["dq"] = q, dq
    else:
        n_contact = sum(v.name.startswith("contact[") for v in md.modelVariables)
        sig = np.zeros(n, dtype=[("time", float)] + [(f"q[{i + 1}]", float) for i in range(nq)]
                       + [(f"dq[{i + 1}]", float) for i in range(nq)]
                       + [(f"contact[{i + 1}]", bool) for i in range(n_contact)])
        for i in range(nq):
            sig[f"q[{i + 1}]"], sig[f"dq[{i + 1}]"] = q[:, i], dq[:, i]
        for i in range(n_contact):
            sig[f"contact[{i + 1}]"] = (np.arange(n) // 50 + i) % 2 == 0
    sig["time"] = t
    return sig


@pytest.fixture(scope="module")
def built(cfmu):
    """The C FMUs first (see conftest), then the Python ones."""
    c = {(m, v): str(cfmu(m, v)) for m in LAWS if LAWS[m].source.is_file()
         for v in ("2.0", "3.0")}
    py = {(m, "2.0"): str(build_fmu(FMU_SPECS[PYTHON_UNIT[m]], DEFAULT_FMU_DIR)) for m in LAWS}
    py |= {(m, "3.0"): str(build_fmu(FMU_SPECS[PYTHON_UNIT[m]], DEFAULT_FMU3_DIR,
                                     fmi_version="3.0")) for m in LAWS}
    return c, py


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
@pytest.mark.parametrize("model", ["RaibertController", "HopperController"])
def test_law_gives_the_python_outputs_bit_for_bit(built, model, fmi_version):
    _present(model)
    c, py = built
    md = read_model_description(c[(model, fmi_version)])
    sig = _signals(md, model, 301, fmi_version == "3.0")
    kw = {"stop_time": 0.3, "step_size": H, "output_interval": H, "input": sig}
    rc = fmpy.simulate_fmu(c[(model, fmi_version)], **kw)
    rp = fmpy.simulate_fmu(py[(model, fmi_version)], **kw)
    assert rc.dtype.names == rp.dtype.names
    for name in rp.dtype.names:
        assert rc[name].tobytes() == rp[name].tobytes(), name
    torques = rc["T"] if fmi_version == "3.0" else rc["T[1]"]
    assert np.abs(torques).max() > 0.1


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
def test_c_raibert_trots_in_the_master_as_the_python_one(built, fmi_version, tmp_path):
    """1.5 s of the default trot (plant + Raibert, our master) with the C controller FMU in
    place of the Python one: the same results.csv, byte for byte."""
    _present("RaibertController")
    from cosim.config.load import load_system
    from cosim.run.runner import RunRequest, run

    c, py = built
    out = {}
    for name, fmu in (("c", c[("RaibertController", fmi_version)]),
                      ("py", py[("RaibertController", "2.0")])):
        system = load_system("trot")
        system.replace_fmu("controller", fmu)
        out[name] = tmp_path / name
        result = run(RunRequest(system=system, stop_time=1.5, step=H, out_dir=out[name],
                                plots=False))
        assert result.summary["status"] == "completed"
    assert (out["c"] / "results.csv").read_bytes() == (out["py"] / "results.csv").read_bytes()
