"""Studies made of many runs: the return-map eigenvalue analysis and gain sweeps.

Imports: ``cosim.run`` and below.
"""
