"""Every C law of controller/c/ in our shell (cosim.export.c_unit.LAWS, the table
controller/fmus.py): its FMUs pass FMPy's validation (FMI 2.0 and 3.0) and give what the Python
FMUs they replaced gave, torques and diagnostics bit for bit through fmpy.simulate_fmu with the
same input signals (contact switching, so the laws' phases change): the Python FMUs' results
are recorded in data/python_outputs.npz (record_python_fmus.py, ran at 7c46d49). The C
Raibert FMU also trots in our master, from the FMU `quadcosim build` makes."""

from __future__ import annotations

import json

import fmpy
import numpy as np
import pytest
from cunit_support import DATA
from fmpy import read_model_description
from fmpy.validation import validate_fmu
from quadcosim.cosim.export.c_unit import LAWS
from record_python_fmus import law_signals, standpd_signals

H = 1e-3


@pytest.fixture(scope="module")
def recorded() -> tuple[dict, dict[str, np.ndarray]]:
    with np.load(DATA / "python_outputs.npz") as z:
        return json.loads(str(z["meta"])), {k: z[k] for k in z.files if k != "meta"}


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
@pytest.mark.parametrize("model", sorted(LAWS))
def test_every_law_validates(cfmu, model, fmi_version):
    assert validate_fmu(str(cfmu(model, fmi_version))) == []


def _same(rc: np.ndarray, rp: np.ndarray) -> None:
    assert rc.dtype.names == rp.dtype.names
    for name in rp.dtype.names:
        assert rc[name].tobytes() == rp[name].tobytes(), name


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
@pytest.mark.parametrize("model", ["RaibertController", "HopperController"])
def test_law_gives_the_python_fmus_outputs_bit_for_bit(cfmu, recorded, model, fmi_version):
    meta, arrays = recorded
    case = f"{model}-{fmi_version}"
    fmu = str(cfmu(model, fmi_version))
    sig = law_signals(read_model_description(fmu), model, 301, fmi_version == "3.0")
    rc = fmpy.simulate_fmu(fmu, input=sig, **meta[case]["kwargs"])
    _same(rc, arrays[f"{case}/output"])
    torques = rc["T"] if fmi_version == "3.0" else rc["T[1]"]
    assert np.abs(torques).max() > 0.1


@pytest.mark.parametrize("fmi_version", ["2.0", "3.0"])
@pytest.mark.parametrize("name", ["every-step", "held-2-steps", "t0-limit"])
def test_standpd_gives_the_python_fmus_torques_bit_for_bit(cfmu, recorded, name, fmi_version):
    """Every step, held over 2 steps (Ts = 2 h), from t0 = 0.25 s with a parameter set."""
    meta, arrays = recorded
    case = f"StandPD-{name}-{fmi_version}"
    kw = dict(meta[case]["kwargs"])
    sig = standpd_signals(fmi_version, kw["start_time"],
                          round((kw["stop_time"] - kw["start_time"]) / H) + 1)
    rc = fmpy.simulate_fmu(str(cfmu("StandPD", fmi_version)), input=sig, **kw)
    _same(rc, arrays[f"{case}/output"])
    t = (np.asarray(rc["T"]) if fmi_version == "3.0"
         else np.stack([rc[f"T[{j + 1}]"] for j in range(12)], axis=1))
    assert not t[0].any()  # 0 before the first sample
    assert np.abs(t).max() > 1.0  # the law acted
    if name == "held-2-steps":  # zero-order hold: rows 1 and 2 hold sample 0, 3 and 4 ...
        odd, even = t[1::2], t[2::2]
        assert (odd[:len(even)] == even).all() and (even[:len(odd) - 1] != odd[1:]).any()


def test_c_raibert_trots_in_our_master(tmp_path):
    """1.5 s of the default trot (plant + the C Raibert FMU `quadcosim build` makes): it trots
    (both pairs alternate, no fall) and runs the same twice, byte for byte."""
    from quadcosim.cosim.config.load import load_system
    from quadcosim.cosim.export.builder import FMU_SPECS, build_fmu
    from quadcosim.cosim.results.reading import read_run
    from quadcosim.cosim.run.runner import RunRequest, run

    build_fmu(FMU_SPECS["raibert"])
    build_fmu(FMU_SPECS["plant"])
    out = {}
    for name in ("a", "b"):
        out[name] = tmp_path / name
        result = run(RunRequest(system=load_system("trot"), stop_time=1.5, step=H,
                                out_dir=out[name], plots=False))
        assert result.summary["status"] == "completed" and not result.summary["fell"]
    assert (out["a"] / "results.csv").read_bytes() == (out["b"] / "results.csv").read_bytes()
    phase = read_run(out["a"]).results["phase"]
    assert set(np.unique(phase).astype(int)) == {0, 1, 2, 3}
