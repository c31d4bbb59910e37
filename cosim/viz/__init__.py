"""Figures and animations drawn from a run's results.

Imports: ``cosim.analysis`` and below, ``params.contract``; computes no metric of its own.
"""
