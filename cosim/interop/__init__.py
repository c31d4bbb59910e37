"""Other tools: SSP 1.0 export, libcosim as a second master.

Imports: ``cosim.run`` and below.
"""
