"""An FMPy ``FMU2Slave`` with a logger of its own, for tests that call an FMU by hand."""

from __future__ import annotations

from fmpy import calloc, free
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2OK,
)


def status(fn, *args) -> int:
    """The fmi2Status of an FMPy call (FMPy raises for Discard, Error and Fatal; its raw
    ``fmi2Xxx`` functions return the status, its methods mostly nothing)."""
    try:
        result = fn(*args)
    except FMICallException as e:
        return e.status
    return result if isinstance(result, int) else fmi2OK


class LoggedSlave:
    """``fmu`` (an instantiated FMU2Slave) and ``log``: the (status, category, message) of
    every message, the message with the FMU's doubled '%' undone (it is a printf format)."""

    def __init__(self, md, unzipdir: str, model_identifier: str, name: str = "qc",
                 logging: bool = True) -> None:
        self.log: list[tuple[int, str, str]] = []

        def logger(env, instance, status, category, message):
            self.log.append((status, category.decode(), message.decode().replace("%%", "%")))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self.name = name
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=model_identifier, instanceName=name)
        self.fmu.instantiate(callbacks=self.callbacks, loggingOn=logging)

    def free(self) -> None:
        self.fmu.freeInstance()
