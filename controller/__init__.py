"""The controllers: control laws in C, their parameter schemas, the FMUs they become.

* ``controller/c/`` -- StandPD (joint PD holding the stand), the Raibert trot controller of
  thesis ch. 3 and the planar Raibert hopper, as one C99 implementation behind
  ``controller/c/qc_law.h``; :mod:`controller.c.binding` runs them from Python (ctypes, the
  library ``setup.py`` builds); see ``controller/c/README.md`` and docs/controllers-in-c.md;
* :mod:`controller.params`, :mod:`controller.hopper.params` -- the schemas of
  ``params/raibert.toml``, ``params/standpd.toml`` and ``params/hopper.toml`` (the build-time
  checks of the FMUs' parameters, and the sample-period check);
* :mod:`controller.fmus` -- the controller FMUs ``quadcosim build`` makes from the C laws
  (:mod:`cosim.export.c_unit`): no Python inside them.

The controllers never import :mod:`plant` or :mod:`cosim`. The Python cores the C laws were
written from are the tests' recorded reference (``tests/controller/reference/``), not part of
the product.

Imports: ``params``; never ``plant`` or ``cosim``.
"""
