"""The Exudyn plants: the quadruped (:mod:`plant.quadruped`) and the planar leg
(:mod:`plant.leg2d`), each a plain-Python stepping core on the shared Exudyn base
(:mod:`plant.tree_plant`) with its kernels in C (:mod:`plant.c`), and each a thin FMU shell
(:mod:`plant.plant_fmu`) around its core.

Imports: ``params``, ``fmu_shell``, exudyn and numpy; never ``controller`` or ``cosim``.
"""
