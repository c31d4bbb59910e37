"""The co-simulation master and the ``quadcosim`` command line, in layers that import one way.

From the bottom: ``errors``, ``paths``, ``cache``, ``native`` (the C libraries built into the
package); ``config`` (system, scenario, sweep files); ``export`` (building our FMUs);
``results`` (run folder files); ``analysis`` (metrics from results); ``viz`` (figures from
results and metrics); ``fmi`` (FMU files, instances, the contract check); ``master`` (the
co-simulation); ``run`` (one run into a run folder); ``studies``, ``interop``, ``tools`` (many
runs, other tools, the benchmark); ``cli``. A module imports only from its own layer's package
and the layers below (:data:`LAYERS`, checked by tests/cosim/test_layers.py); the units'
packages (``plant``, ``controller``, ``fmu_shell``) never import ``cosim``. See
docs/architecture.md.
"""

#: the layers of ``cosim``, from the bottom: a module may import its own package and those of
#: the layers before its own
LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "paths", "cache", "native"),
    ("config",),
    ("export",),
    ("results",),
    ("analysis",),
    ("viz",),
    ("fmi",),
    ("master",),
    ("run",),
    ("studies", "interop", "tools"),
    ("cli",),
)
