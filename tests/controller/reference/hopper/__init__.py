"""The recorded reference planar hopper (see :mod:`reference`)."""
