"""Configuration files: system descriptions, scenarios and sweep specifications, each read with
the file and key named in every error.

Imports: ``cosim.errors``, ``cosim.paths``, ``cosim.cache`` and ``params``; opens no FMU.
"""
