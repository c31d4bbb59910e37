"""The recorded reference: the Python control laws as the product ran them until the laws
moved to C (``controller/c/``), kept for the tests only, never shipped or imported by the
product.

These are the Python cores of commit 7c46d49 (``controller/kinematics.py``, ``laws.py``,
``terrain.py``, ``base.py``, ``raibert/{core,sample,phases}.py``, ``standpd/core.py``,
``hopper/core.py``), moved here with their code unchanged: only the module paths of their
imports (and of their docstrings' cross references) now say ``reference.`` instead of
``controller.``, and ``base.py`` lost ``module_build`` (how the FMU had compiled them). They
still load their parameters with the product's schemas (``controller.params``,
``controller.hopper.params``).

What uses them:

* ``tests/controller/c/record_vectors.py`` recorded ``tests/controller/c/data/*.npz`` from
  them; the C laws replay those recordings bit for bit (``test_claw_vectors.py``) and meet
  the cores live on random inputs and in closed loop (``test_claw_random.py``,
  ``test_claw_raibert.py``, ``test_claw_hopper.py``);
* the by-hand checks of ``tests/controller/raibert/test_raibert_law.py`` compute their
  expectations with :mod:`reference.kinematics`;
* ``test_reference_*.py`` beside this package test the reference's own kinematics, laws and
  terrain estimate against the plant, finite differences and the thesis.

Importable as ``reference`` in the tests under ``tests/controller/`` (``conftest.py`` there
puts this folder's parent on ``sys.path``).
"""
