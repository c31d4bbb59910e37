"""Record what the Python controller FMUs gave, for the C-law FMU tests (ran once, committed).

The project's controller FMUs were Python FMUs (``controller/*/..._fmu.py`` on
``controller/sampled_fmu.py``) until they were replaced by the C laws in ``fmu_shell/cunit/``.
This script ran at commit 7c46d49, the last one with those FMUs, in a clean export of it::

    git archive 7c46d49 | tar -x -C /tmp/before && cd /tmp/before
    .venv/bin/python -m quadcosim build
    for part in descriptions RaibertController HopperController StandPD; do
        .venv/bin/python tests/fmu_shell/cunit/record_python_fmus.py OUT_DIR $part
    done

(one process per model: two Python FMUs in one process share the modules of the same name,
see README "Running our FMUs elsewhere"; ``merge`` then joins the parts).

It writes into ``OUT_DIR`` (``tests/fmu_shell/cunit/data/`` of this repository):

* ``python_descriptions.json``: per model and FMI version, every model variable of the Python
  FMU's description as ``[name, value reference, type, causality, variability, initial,
  description, start, dimensions]``, and ``modelName``, ``description``, ``author``,
  ``defaultExperiment`` and the outputs' dependencies;
* ``python_outputs.npz``: ``fmpy.simulate_fmu`` of the Python FMUs: per case its results
  (``CASE/output``, a structured array) for the input signals of :func:`law_signals` and
  :func:`standpd_signals` (deterministic; the tests make them again), and ``meta`` (JSON: each
  case's model, FMI version and keyword arguments). The cases: Raibert and hopper controller,
  0.3 s with contacts switching every 50 ms; StandPD every step, held over two steps
  (``control.sample_period`` = 2 ms) and from t0 = 0.25 s with ``gains.torque_limit`` = 20 N m.

``test_cunit_build.py`` and ``test_cunit_laws.py`` hold the C-law FMUs to these files.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import fmpy
import numpy as np
from fmpy import read_model_description

H = 1e-3
MODELS = ("StandPD", "RaibertController", "HopperController")
VERSIONS = ("2.0", "3.0")
#: the stand each law's signals vary around (q)
STANDS = {"RaibertController": [0, 0, 0.38, 0, 0, 0] + [0, -0.6, 1.2] * 4,
          "HopperController": [0, 0.40, 0, -0.6, 1.2],
          "StandPD": [0, 0, 0.38, 0, 0, 0] + [0, -0.6, 1.2] * 4}
#: StandPD cases: (name, start time, steps, start values)
STANDPD_CASES = (("every-step", 0.0, 200, {}),
                 ("held-2-steps", 0.0, 200, {"control.sample_period": 2e-3}),
                 ("t0-limit", 0.25, 120, {"gains.torque_limit": 20.0}))


def law_signals(md: Any, model: str, n: int, arrays: bool) -> np.ndarray:
    """Inputs around the stand, sines in q and dq, contacts switching every 50 steps (FMI 3.0:
    q and dq only: FMPy 0.3 takes Float64 array signals of one size and no Boolean arrays)."""
    stand = STANDS[model]
    t = H * np.arange(n)
    nq = len(stand)
    q = np.array(stand) + 0.02 * np.sin(7 * t[:, None] + np.arange(nq))
    dq = 0.1 * np.cos(5 * t[:, None] + np.arange(nq))
    if arrays:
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


def standpd_signals(fmi_version: str, t0: float, n: int) -> np.ndarray:
    """Inputs around the stand with noise, contacts switching, vx_des moving."""
    rng = np.random.default_rng(7)
    t = t0 + H * np.arange(n)
    q = np.tile([0.0, 0.0, 0.38, 0.0, 0.0, 0.0] + [0.0, -0.6, 1.2] * 4, (n, 1))
    q += 0.05 * rng.standard_normal((n, 18))
    dq = 0.5 * rng.standard_normal((n, 18))
    contact = rng.random((n, 4)) < 0.7
    if fmi_version == "3.0":
        out = np.zeros(n, dtype=[("time", float), ("q", float, (18,)), ("dq", float, (18,))])
        out["q"], out["dq"] = q, dq
    else:
        fields = [("time", float)] + [(f"q[{i + 1}]", float) for i in range(18)] \
            + [(f"dq[{i + 1}]", float) for i in range(18)] \
            + [(f"contact[{i + 1}]", bool) for i in range(4)] + [("vx_des", float)]
        out = np.zeros(n, dtype=fields)
        for i in range(18):
            out[f"q[{i + 1}]"], out[f"dq[{i + 1}]"] = q[:, i], dq[:, i]
        for i in range(4):
            out[f"contact[{i + 1}]"] = contact[:, i]
        out["vx_des"] = np.linspace(0, 0.3, n)
    out["time"] = t
    return out


def _start(v: Any) -> Any:
    if v.start is None:
        return None
    if v.type in ("Real", "Float64"):
        return [float(x) for x in str(v.start).split()]
    return str(v.start)


def description_rows(fmu: str) -> dict[str, Any]:
    """What the tests compare of a model description."""
    md = read_model_description(fmu)
    rows = [[v.name, v.valueReference, v.type, v.causality, v.variability, v.initial,
             v.description, _start(v),
             [d.start for d in v.dimensions] if getattr(v, "dimensions", None) else None]
            for v in md.modelVariables]
    de = md.defaultExperiment
    return {"variables": rows, "modelName": md.modelName, "description": md.description,
            "author": md.author,
            "defaultExperiment": [getattr(de, a) for a in ("startTime", "stopTime", "stepSize",
                                                             "tolerance")],
            "outputs": [[u.variable.name, [d.name for d in (u.dependencies or [])]]
                        for u in md.outputs]}


def main(out_dir: Path, part: str) -> None:
    """Record one part: ``descriptions``, a model's outputs, or ``merge`` the parts."""
    from quadcosim.cosim.paths import DEFAULT_FMU3_DIR, DEFAULT_FMU_DIR

    fmus = {(m, v): str((DEFAULT_FMU_DIR if v == "2.0" else DEFAULT_FMU3_DIR) / f"{m}.fmu")
            for m in MODELS for v in VERSIONS}
    out_dir.mkdir(parents=True, exist_ok=True)
    if part == "descriptions":
        (out_dir / "python_descriptions.json").write_text(json.dumps(
            {f"{m} {v}": description_rows(f) for (m, v), f in fmus.items()}, indent=1) + "\n")
        return
    if part == "merge":
        arrays: dict[str, np.ndarray] = {}
        meta: dict[str, Any] = {}
        for m in MODELS:
            with np.load(out_dir / f"part-{m}.npz") as z:
                meta |= json.loads(str(z["meta"]))
                arrays |= {k: z[k] for k in z.files if k != "meta"}
            (out_dir / f"part-{m}.npz").unlink()
        np.savez_compressed(out_dir / "python_outputs.npz", meta=np.array(json.dumps(meta)),
                            **arrays)
        for f in ("python_descriptions.json", "python_outputs.npz"):
            print(out_dir / f, (out_dir / f).stat().st_size, "bytes")
        return
    arrays = {}
    meta = {}
    for model in [m for m in ("RaibertController", "HopperController") if m == part]:
        for v in VERSIONS:
            md = read_model_description(fmus[model, v])
            sig = law_signals(md, model, 301, v == "3.0")
            kw = {"stop_time": 0.3, "step_size": H, "output_interval": H}
            case = f"{model}-{v}"
            arrays[f"{case}/output"] = fmpy.simulate_fmu(fmus[model, v], input=sig, **kw)
            meta[case] = {"model": model, "fmi_version": v, "kwargs": kw}
    for name, t0, steps, start in STANDPD_CASES if part == "StandPD" else ():
        for v in VERSIONS:
            sig = standpd_signals(v, t0, steps + 1)
            kw = {"start_time": t0, "stop_time": t0 + steps * H, "step_size": H,
                  "output_interval": H, "start_values": dict(start),
                  "fmi_type": "CoSimulation"}
            case = f"StandPD-{name}-{v}"
            arrays[f"{case}/output"] = fmpy.simulate_fmu(fmus["StandPD", v], input=sig, **kw)
            meta[case] = {"model": "StandPD", "fmi_version": v, "kwargs": kw}
    np.savez_compressed(out_dir / f"part-{part}.npz", meta=np.array(json.dumps(meta)), **arrays)


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2])
