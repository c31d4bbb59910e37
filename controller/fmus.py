"""The controller FMUs this package builds: each is a control law in C (``controller/c/``) in
the C-law FMU shell (``fmu_shell/cunit/``), built by :mod:`cosim.export.c_unit`.

One entry per FMU, by the short name :mod:`cosim.export.builder` knows it by (``FMU_SPECS``):

* ``model``: the law's ``QcLaw.name``, the FMU's model name, model identifier and file name
  (systems name FMUs by file name);
* ``source``, ``getter``: the law's C file (relative to this folder) and the function returning
  its ``const QcLaw *``;
* ``parameters``, ``schema``: the parameter file (relative to the repository) and its Python
  schema (``module:Class``), which check the file at build time and give every parameter's
  start, unit, bounds and doc;
* ``default_experiment``: the FMU's ``DefaultExperiment`` (s).

The rest of each description comes from the law's C tables (description, parameters,
diagnostics with units and descriptions, command names) and the contract module
(``params/contract.py``, ``params/contract_leg2d.py``: the contract vectors and the commands).
Plain data: the builder reads this file without importing the package.
"""

FMU_C_LAWS: dict[str, dict] = {
    "raibert": {
        "model": "RaibertController",
        "source": "c/raibert.c",
        "getter": "qc_raibert_law",
        "parameters": "params/raibert.toml",
        "schema": "quadcosim.controller.params:RaibertParams",
        "default_experiment": {"startTime": 0.0, "stopTime": 10.0, "stepSize": 1e-3},
    },
    "standpd": {
        "model": "StandPD",
        "source": "c/standpd.c",
        "getter": "qc_standpd_law",
        "parameters": "params/standpd.toml",
        "schema": "quadcosim.controller.params:StandPDParams",
        "default_experiment": {"startTime": 0.0, "stopTime": 10.0, "stepSize": 1e-3},
    },
    "hopper": {
        "model": "HopperController",
        "source": "c/hopper.c",
        "getter": "qc_hopper_law",
        "parameters": "params/hopper.toml",
        "schema": "quadcosim.controller.hopper.params:HopperParams",
        "default_experiment": {"startTime": 0.0, "stopTime": 10.0, "stepSize": 1e-3},
    },
}
