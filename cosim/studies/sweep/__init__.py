"""Gain sweeps on Dask: grid, random or refinement search over controller gains.

The sweep file (:mod:`cosim.config.sweep`) says what to vary and what to measure. Metrics
(each point computes all of ``metrics``; ``objective`` is minimized):

``spectral_radius``
    Of the thesis's 6x6 Jacobian of the every-other-apex map (:mod:`cosim.studies.returnmap`).
``spectral_radius_full``
    Of the ERA realization of the map's Markov parameters: the full-state modes the six states
    see (needs ``markov_strides >= 2``).
``scenario:NAME`` or ``scenario:NAME+NAME+...``
    The sum of the measured values (recovery times, s) of the targets of scenario ``NAME``
    (``params/scenarios/NAME.toml``), e.g. ``scenario:roll-0.1``, summed over the scenarios
    joined by ``+``; each scenario's value is also recorded as ``scenario:NAME``. A target that
    never recovers makes the point infeasible.

Modules: :mod:`.spec` (checks against the system and the metrics), :mod:`.evaluate` (one
point, in a worker), :mod:`.search` (grid, random, refine), :mod:`.store` (the JSON-lines
results table and resuming), :mod:`.runner` (the Dask cluster), :mod:`.summary`.

Imports: ``cosim.run`` and below, Dask.
"""

from quadcosim.cosim.studies.sweep.runner import LOCAL_DASHBOARD, HardExitPlugin, run_sweep
from quadcosim.cosim.studies.sweep.search import random_points
from quadcosim.cosim.studies.sweep.spec import load_sweep
from quadcosim.cosim.studies.sweep.store import RESULTS_FILE, point_key, read_results
from quadcosim.cosim.studies.sweep.summary import format_summary

__all__ = [
    "LOCAL_DASHBOARD",
    "RESULTS_FILE",
    "HardExitPlugin",
    "format_summary",
    "load_sweep",
    "point_key",
    "random_points",
    "read_results",
    "run_sweep",
]
