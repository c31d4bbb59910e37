"""The 18-DOF quadruped plant: parameters, contact kernel, Exudyn stepping core, FMU shell.

Imports: ``plant``, ``params``, ``fmu_shell``; never ``controller`` or ``cosim``.
"""
