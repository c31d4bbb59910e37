"""The control laws in C: StandPD, the Raibert trot controller and the 2D hopper, one
implementation behind one interface (``qc_law.h``); the controller FMUs run them in the C-law
FMU shell (``fmu_shell/cunit/``, built by :mod:`cosim.export.c_unit`).

``binding`` loads the shared library that the package's build step compiles (``setup.py``) and
runs the laws from Python (the bench, the return map's tools, the tests). The laws are
bit-identical to the Python cores they were written from, now the tests' recorded reference
(``tests/controller/reference/``).

Imports: the standard library and numpy (the binding); the C includes only libm.
"""
