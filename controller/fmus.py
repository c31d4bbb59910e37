"""The controller FMUs this package builds: short name -> FMU script in this folder.

Read by :func:`cosim.build.build_all`.
"""

FMU_SCRIPTS: dict[str, str] = {
    "raibert": "raibert_fmu.py",
    "standpd": "standpd_fmu.py",
    "hopper": "hopper_fmu.py",
}
