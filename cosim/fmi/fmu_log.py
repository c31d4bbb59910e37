"""FMU log messages: the fmi2CallbackFunctions of an instance and where its messages go.

Every message an instance logs goes to the Python logger ``cosim.fmu.<instance>``; its
Discard/Error/Fatal messages are also kept (:class:`FmuLog`) so that an error names what the
FMU said. FMPy's native logger proxy, which formats the variadic message in C, keeps one
Python function for the whole process, so every instance's messages arrive at one trampoline
that finds the instance by the component environment pointer of its callbacks struct.
"""

from __future__ import annotations

import ctypes
import itertools
import logging
import weakref
from collections import deque

from fmpy import calloc, free
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from fmpy.logging import addLoggerProxy
from quadcosim.cosim.errors import STATUS_NAMES

#: FMU log status -> Python logging level
_LEVELS = (logging.DEBUG, logging.WARNING, logging.WARNING, logging.ERROR, logging.CRITICAL,
           logging.INFO)


class FmuLog:
    """The log of one FMU instance: forwards every message to ``cosim.fmu.<instance>`` and
    keeps the last Discard/Error/Fatal ones for error messages.

    Attributes
    ----------
    count : int
        Discard/Error/Fatal messages logged so far (a mark for :meth:`since`).
    errors : int
        Error/Fatal messages logged so far.
    """

    #: Discard/Error/Fatal messages of all instances so far: unchanged means every instance's
    #: ``count`` and ``errors`` are too (the exchange engine takes its marks only then)
    total = 0
    #: ``total`` where C reads it (the master's C loop of whole steps, cosim.master.blocks)
    shared_total = ctypes.c_long(0)

    def __init__(self, instance: str) -> None:
        self.logger = logging.getLogger(f"cosim.fmu.{instance}")
        self.recent: deque[tuple[int, str]] = deque(maxlen=20)
        self.count = 0
        self.errors = 0

    def on_log(self, status: int, category: bytes | None, message: bytes | None) -> None:
        """One message from the FMU (called from C: never raises)."""
        try:
            text = message.decode("utf-8", "replace") if message else ""
            cat = category.decode("utf-8", "replace") if category else ""
            level = _LEVELS[status] if 0 <= status < len(_LEVELS) else logging.ERROR
            if status >= 2:
                self.recent.append((status, " ".join(text.split())))
                self.count += 1
                self.errors += status >= 3
                FmuLog.total += 1
                FmuLog.shared_total.value = FmuLog.total
            self.logger.log(level, "[%s%s] %s", STATUS_NAMES[status] if status < 6 else status,
                            f" {cat}" if cat else "", text)
        except Exception:  # never let an exception cross the C boundary
            pass

    def since(self, mark: int | None = None) -> str:
        """Discard/Error/Fatal messages logged since message number ``mark`` (default: the
        last one), joined with `` | ``; ``""`` if none."""
        if not self.recent:
            return ""
        k = 1 if mark is None else min(self.count - mark, len(self.recent))
        return " | ".join(text for _, text in list(self.recent)[-k:]) if k > 0 else ""


#: component-environment key -> the log of that instance
_TARGETS: weakref.WeakValueDictionary[int, FmuLog] = weakref.WeakValueDictionary()
_KEYS = itertools.count(1)


def _dispatch(env, instance, status, category, message) -> None:
    """The process-wide logger: hands a message to the log of its instance."""
    target = _TARGETS.get(env or 0)
    if target is not None:
        target.on_log(status, category, message)
        return
    try:  # an instance we do not know (should not happen): still say it
        name = instance.decode("utf-8", "replace") if instance else "?"
        text = message.decode("utf-8", "replace") if message else ""
        logging.getLogger(f"cosim.fmu.{name}").log(
            _LEVELS[status] if 0 <= status < len(_LEVELS) else logging.ERROR, "%s", text)
    except Exception:
        pass


#: the one ctypes logger of the process (kept alive here for every callbacks struct)
_LOGGER = fmi2CallbackLoggerTYPE(_dispatch)


def make_callbacks(target: FmuLog) -> fmi2CallbackFunctions:
    """A callbacks struct whose messages reach ``target``; keep it alive as long as the
    instance it is given to."""
    key = next(_KEYS)
    _TARGETS[key] = target
    cb = fmi2CallbackFunctions()
    cb.logger = _LOGGER
    cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
    cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
    cb.componentEnvironment = key
    addLoggerProxy(ctypes.byref(cb))  # formats the variadic message in C
    return cb
