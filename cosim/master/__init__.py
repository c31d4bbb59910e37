"""The co-simulation master (:mod:`~cosim.master.core`): checks before the first call
(:mod:`~cosim.master.checks`), the propagation order and algebraic loops
(:mod:`~cosim.master.graph`), the exchange buffers (:mod:`~cosim.master.exchange`), start
values and events (:mod:`~cosim.master.values`), snapshots (:mod:`~cosim.master.snapshot`),
coupling schemes, fall detection, input signals.

Imports: ``cosim.fmi`` and below; writes no files, knows no robot.
"""
