"""The recorded reference Raibert trot controller (see :mod:`reference`)."""
