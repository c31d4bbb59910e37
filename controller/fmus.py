"""The controller FMUs this package builds: short name -> FMU script (relative to this folder).

Read by :func:`cosim.export.builder.build_all`.
"""

FMU_SCRIPTS: dict[str, str] = {
    "raibert": "raibert/raibert_fmu.py",
    "standpd": "standpd/standpd_fmu.py",
    "hopper": "hopper/hopper_fmu.py",
}

#: modules compiled with mypyc into an FMU (paths relative to the repository root), shipped
#: beside their sources; ``QUADCOSIM_COMPILE=0`` builds without (see cosim.export.builder)
FMU_COMPILED: dict[str, tuple[str, ...]] = {
    "raibert": ("controller/kinematics.py", "controller/laws.py", "controller/terrain.py",
                "controller/raibert/phases.py", "controller/raibert/sample.py",
                "controller/raibert/core.py"),
    "standpd": ("controller/laws.py", "controller/standpd/core.py"),
}
