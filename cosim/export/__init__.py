"""Building the project's FMUs from their Python cores.

Imports: ``cosim.config`` and below, ``params``, the units' packages for their schemas and
descriptions; runs no co-simulation.
"""
