"""The trot's return map (thesis §4.2, Fig. 4.5): apex ``k`` -> apex ``k + 2`` on six states,
its Jacobian and eigenvalues, the full-state modes, and a check of the linearization.

Modules: :mod:`.apex` (the map's state and apexes), :mod:`.driver` (evaluating the map with
the co-simulation), :mod:`.numerics` (central differences, step choice, ERA),
:mod:`.options`, :mod:`.analysis` (:func:`analyze`), :mod:`.gains` (the controller's gain
sets), :mod:`.report` and :mod:`.plots` (what ``quadcosim eig`` prints and draws).

Imports: ``cosim.run`` and below, ``params.contract``.
"""

from quadcosim.cosim.studies.returnmap.analysis import analyze
from quadcosim.cosim.studies.returnmap.apex import STATE_SCALES, detect_apexes
from quadcosim.cosim.studies.returnmap.driver import ReturnMap
from quadcosim.cosim.studies.returnmap.gains import controller_gain_sets, select_gain_set
from quadcosim.cosim.studies.returnmap.numerics import (
    central_jacobian,
    choose_step,
    era,
    spectral_radius,
    step_study,
)
from quadcosim.cosim.studies.returnmap.options import (
    DEFAULT_CHECK_STRIDES,
    DEFAULT_MARKOV_STRIDES,
    DEFAULT_SETTLE_TIME,
    ReturnMapOptions,
)
from quadcosim.cosim.studies.returnmap.plots import plot_eigenvalues
from quadcosim.cosim.studies.returnmap.report import format_result

__all__ = [
    "DEFAULT_CHECK_STRIDES",
    "DEFAULT_MARKOV_STRIDES",
    "DEFAULT_SETTLE_TIME",
    "STATE_SCALES",
    "ReturnMap",
    "ReturnMapOptions",
    "analyze",
    "central_jacobian",
    "choose_step",
    "controller_gain_sets",
    "detect_apexes",
    "era",
    "format_result",
    "plot_eigenvalues",
    "select_gain_set",
    "spectral_radius",
    "step_study",
]
