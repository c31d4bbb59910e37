"""The FMI 2.0 layer: an FMU file (:mod:`~cosim.fmi.fmu_file`: model description, extraction
cache), one instance (:mod:`~cosim.fmi.unit`: life cycle, status), its log messages
(:mod:`~cosim.fmi.fmu_log`), the binary's functions for the per-step calls
(:mod:`~cosim.fmi.binding`), its exchange buffers (:mod:`~cosim.fmi.port`), and the unit
contract check (:mod:`~cosim.fmi.contract_check`).

Imports: ``cosim.viz`` and below (in practice ``config``, ``cache``, ``errors``),
``params.contract``; knows no other unit.
"""
