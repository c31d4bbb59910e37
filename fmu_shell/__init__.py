"""The FMU-side runtime shipped in every FMU we build: variable blocks and the slave base
(:mod:`fmu_shell.blocks`), the Python side of our FMU binary (:mod:`fmu_shell.host`), its
Python/C interface generated from ``fmu_shell/binary/qc_interface.h``
(:mod:`fmu_shell.bridge_interface`) and the FMU state format (:mod:`fmu_shell.state_codec`).

Imports: the standard library, numpy, pythonfmu and ``params``; never ``cosim``, ``plant`` or
``controller`` (it ships in every FMU).
"""

from quadcosim.fmu_shell.blocks import Block, BlockSlave

__all__ = ["Block", "BlockSlave"]
