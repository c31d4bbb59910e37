"""Metrics computed from a run's results (basic, scenario targets, the planar hopper) and what
they and the figures share: the contract a run's columns follow (:mod:`~cosim.analysis.columns`),
the settle time (:mod:`~cosim.analysis.settle`), the heading frame and the flight apex
(:mod:`~cosim.analysis.frames`).

Imports: ``cosim.results`` and below, ``params`` (the contracts as data); no FMI, no robot by
name.
"""
