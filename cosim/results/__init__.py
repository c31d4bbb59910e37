"""The files of a run folder: ``results.csv`` or ``results.npy`` written as the run goes,
``strings.csv``, ``summary.json``, and reading a run back (:mod:`~cosim.results.run_folder`).

Layer: imports ``cosim.errors`` and ``cosim.paths`` only; knows no FMI and no robot.
"""
