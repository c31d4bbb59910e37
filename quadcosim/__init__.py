"""quadcosim: an FMI co-simulation of a trotting quadruped, installed as this one package.

The folders of the checkout are its subpackages (pyproject.toml maps them with package-dir):
``quadcosim.plant`` (plant/), ``quadcosim.controller`` (controller/), ``quadcosim.cosim``
(cosim/, the master and the CLI), ``quadcosim.params`` (params/), ``quadcosim.fmu_shell``
(fmu_shell/, the FMU-side runtime). See docs/architecture.md.
"""

__version__ = "0.1.0"
