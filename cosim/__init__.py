"""The co-simulation master and the ``quadcosim`` command line.

=====================  =====================================================================
``cosim.system``       system descriptions (``params/systems/*.toml``): units, connections
``cosim.scenario``     scenario files (``params/scenarios/*.toml``): start values, events
``cosim.units``        one FMU instance: loading, extraction cache, FMI calls, status, logging
``cosim.contract``     the unit contract of SPEC §4 checked on a model description
``cosim.master``       checks, initialization, the fixed-step loop on t0 + n h
``cosim.schemes``      coupling schemes (Jacobi, Gauss-Seidel), registered by name
``cosim.monitors``     fall detection during a run, metrics after it (registry)
``cosim.results``      results.csv written as the run goes, summary.json, reading runs back
``cosim.runner``       one run from configuration to run folder
``cosim.plots``        the standard figures, several runs overlaid
``cosim.commands``     ``quadcosim run / plot / validate / info``
``cosim.cli``          the ``quadcosim`` entry point; ``cosim.build`` builds the FMUs
``cosim.errors``       ConfigError, ContractError, CosimError, FmuCallError
=====================  =====================================================================
"""
