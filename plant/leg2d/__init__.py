"""The planar single leg plant (thesis 2.5.1): parameters, contact kernel, core, FMU shell.

Imports: ``plant``, ``params``, ``fmu_shell``; never ``controller`` or ``cosim``.
"""
