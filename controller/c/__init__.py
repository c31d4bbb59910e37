"""The control laws in C: one implementation of StandPD, the Raibert trot controller and the
2D hopper behind one interface (``qc_law.h``), bit-identical to the Python cores.

``binding`` loads the shared library that the package's build step compiles (``setup.py``);
the FMU shell for C laws (``fmu_shell/``) uses the same ``qc_law.h``.
"""
