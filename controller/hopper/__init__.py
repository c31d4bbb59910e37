"""The planar Raibert hopper for the single leg (thesis 3.1.1): the schema of its parameter
file (the law itself is ``controller/c/hopper.c``).

Imports: ``params`` and ``controller``; never ``plant`` or ``cosim``.
"""
