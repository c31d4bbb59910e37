"""The recorded reference StandPD (see :mod:`reference`)."""
