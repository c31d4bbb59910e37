"""One FMU instance of a co-simulation: the FMI 2.0 life cycle and status handling.

:class:`Unit` wraps FMPy's ``FMU2Slave``:

* life-cycle calls go through FMPy's ``fmi2*`` wrappers, which raise ``FMICallException`` for
  Discard, Error and Fatal; :class:`Unit` turns that into :class:`~cosim.errors.FmuCallError`
  naming the unit, the call, the simulation time and the last error the FMU logged; the
  per-step calls go to the binary directly (:mod:`cosim.fmi.binding`) and are checked alike;
* Warning statuses are logged (the first few per call, then counted);
* FMU log messages go to the Python logger ``cosim.fmu.<instance>`` (:mod:`cosim.fmi.fmu_log`);
* after Fatal the instance is never called again; :meth:`Unit.close` terminates and frees the
  instance as far as its state allows (FMI 2.0 §2.1.3: no fmi2Terminate after Error, no call
  at all after Fatal).

The FMU file (:mod:`cosim.fmi.fmu_file`) and the exchange buffers (:mod:`cosim.fmi.port`) have
their own modules; their names are importable from here as well.
"""

from __future__ import annotations

import ctypes
import difflib
import logging
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, fmi2Boolean, fmi2Real
from quadcosim.cosim.cache import Extraction, archive_digest
from quadcosim.cosim.errors import ConfigError, FmuCallError
from quadcosim.cosim.fmi.binary_check import binary_path, check_binary
from quadcosim.cosim.fmi.binding import C_TYPES, Binding
from quadcosim.cosim.fmi.fmu_file import (
    CALL_KIND,
    feedthrough_outputs,
    load_description,
    open_extraction,
)
from quadcosim.cosim.fmi.fmu_log import FmuLog, make_callbacks

if TYPE_CHECKING:
    from fmpy.model_description import ScalarVariable

log = logging.getLogger(__name__)

#: warnings logged per (unit, FMI call) before they are only counted
MAX_LOGGED_WARNINGS = 5
#: fmi2StatusKind values (FMI 2.0 §4.2.3)
_LAST_SUCCESSFUL_TIME, _TERMINATED = 2, 3


@dataclass
class CallStats:
    """Wall time spent in a unit's FMI calls during stepping (s) and call counts."""

    do_step: float = 0.0
    get: float = 0.0
    set: float = 0.0
    warnings: dict[str, int] = field(default_factory=dict)


#: how pythonfmu's binary reports a Python exception of the unit
PYTHONFMU_EXCEPTION = "Fatal py exception encountered"


class Unit:
    """An FMI 2.0 FMU instance in the co-simulation (FMI 3.0: :class:`cosim.fmi.unit3.Unit3`).

    Parameters
    ----------
    name : str
        Instance name (unique in the system).
    path : Path
        The ``.fmu`` file.
    role : str, optional
        ``"plant"``, ``"controller"`` or ``""`` (no contract check).
    """

    fmi_version = "2.0"

    def __init__(self, name: str, path: Path, role: str = "", md=None) -> None:
        self.name = name
        self.path = Path(path).resolve()
        self.role = role
        self.md = md if md is not None else load_description(self.path, name)
        self.sha256 = archive_digest(self.path)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.model_identifier = self.md.coSimulation.modelIdentifier
        self.fmu: FMU2Slave | None = None
        self.component = None
        #: the loaded binary's functions for the per-step calls (set by :meth:`instantiate`)
        self.binding: Binding | None = None
        self._do_step = None
        self.state = "loaded"  # loaded, instantiated, initializing, stepping, terminated, freed
        self.failed_status = 0  # worst failure status returned by a call (2..4)
        self.time: float | None = None
        #: the unit asked to end the simulation (fmi2DoStep returned Discard with
        #: fmi2Terminated true) at :attr:`last_successful_time` (s)
        self.terminated = False
        self.last_successful_time: float | None = None
        self.stats = CallStats()
        self.fmu_log = FmuLog(name)
        #: the FMU's folder in the extraction cache (cosim.cache), held while instantiated
        self.extraction: Extraction | None = None
        #: the binary loaded (set by check_binary or instantiate)
        self.library: Path | None = None
        self._callbacks = None  # kept alive as long as the instance

    # ---------------------------------------------------------------- description queries
    @property
    def default_step(self) -> float | None:
        """``DefaultExperiment/stepSize`` of the model description, if given (s)."""
        de = self.md.defaultExperiment
        return float(de.stepSize) if de is not None and de.stepSize is not None else None

    def variable(self, name: str) -> ScalarVariable:
        """The ``ScalarVariable`` named ``name``.

        Raises
        ------
        ConfigError
            With close matches when there is no such variable.
        """
        try:
            return self.variables[name]
        except KeyError:
            close = difflib.get_close_matches(name, list(self.variables), n=3, cutoff=0.5)
            hint = f"; did you mean {', '.join(close)}?" if close else ""
            raise ConfigError(f"unit '{self.name}' ({self.path.name}) has no variable "
                              f"{name!r}{hint}") from None

    def outputs(self) -> list[ScalarVariable]:
        """Output variables, in model-description order."""
        return [v for v in self.md.modelVariables if v.causality == "output"]

    def inputs(self) -> list[ScalarVariable]:
        """Input variables, in model-description order."""
        return [v for v in self.md.modelVariables if v.causality == "input"]

    def feedthrough(self) -> bool:
        """Whether any output depends directly on an input (see :func:`feedthrough_outputs`)."""
        listed, unlisted = feedthrough_outputs(self.md)
        return bool(listed or unlisted)

    def last_error(self, since: int | None = None) -> str:
        """Discard/Error/Fatal messages the FMU logged since message number ``since``
        (default: the last one), joined with `` | ``; ``""`` if none. A Python exception
        reported by pythonfmu's own binary (which names no file or line) gets a hint."""
        text = self.fmu_log.since(since)
        if PYTHONFMU_EXCEPTION in text:
            text += (" (pythonfmu's binary names no file or line: `quadcosim build-unit "
                     "MODULE.py` builds the same FMU class with our binary, whose errors "
                     "give them)")
        return text

    # ---------------------------------------------------------------- FMI calls
    def call(self, fname: str, *args) -> int:
        """Call ``fmi2<fname>`` through FMPy; raise :class:`FmuCallError` on failure.

        Returns the FMI status (0 or 1) of calls that return one.
        """
        if self.failed_status >= 4:
            raise FmuCallError(self.name, fname, self.time, 4,
                               "not called: the instance returned Fatal before")
        mark = self.fmu_log.count
        try:
            status = getattr(self.fmu, fname)(self.component, *args)
        except FMICallException as exc:
            self.failed_status = max(self.failed_status, exc.status)
            raise FmuCallError(self.name, fname, self.time, exc.status,
                               self.last_error(mark)) from None
        if status == 1:
            self.warn(fname)
        return status

    def warn(self, fname: str) -> None:
        """Log a Warning status of ``fname`` (the first few; all are counted)."""
        n = self.stats.warnings.get(fname, 0) + 1
        self.stats.warnings[fname] = n
        if n <= MAX_LOGGED_WARNINGS:
            log.warning("unit '%s': %s at t = %s s returned Warning%s", self.name, fname,
                        self.time, "" if n < MAX_LOGGED_WARNINGS else
                        " (further warnings of this call are only counted)")

    def check_status(self, fname: str, status: int, mark: int) -> None:
        """Log a Warning status; raise :class:`FmuCallError` for Discard, Error, Fatal
        (with the messages logged since message number ``mark``)."""
        if status == 1:
            self.warn(fname)
        elif status:
            self.failed_status = max(self.failed_status, status)
            raise FmuCallError(self.name, fname, self.time, status, self.last_error(mark))

    #: the standard's instantiate and do-step functions (FMI 3.0: cosim.fmi.unit3.Unit3)
    INSTANTIATE, DO_STEP = "fmi2Instantiate", "fmi2DoStep"
    EXIT_INIT = "fmi2ExitInitializationMode"

    def check_binary(self) -> None:
        """Unpack the FMU (held in the cache until the instance is freed) and check that its
        binary loads here (:func:`cosim.fmi.binary_check.check_binary`): a
        :class:`ConfigError` in one line otherwise, before any FMI call."""
        if self.extraction is None or not self.extraction.held:
            self.extraction = open_extraction(self.path, self.sha256)
        self.library = check_binary(self.extraction.path, self.model_identifier,
                                    self.fmi_version, self.name, self.path)

    def instantiate(self) -> None:
        """Load the binary and create the instance (:meth:`_create`, logging on)."""
        if self.extraction is None or not self.extraction.held:
            # held until the instance is freed: the cache never evicts an FMU in use
            self.extraction = open_extraction(self.path, self.sha256)
        unzip = self.extraction.path
        try:
            self.fmu = self._create(str(unzip))
        except Exception as exc:
            self.fmu = None
            self.extraction.release()
            raise FmuCallError(self.name, self.INSTANTIATE, None, -1,
                               f"{exc} {self.last_error()}".strip()) from None
        self.component = self.fmu.component
        if self.library is None:
            self.library = binary_path(unzip, self.model_identifier, self.fmi_version)
        self.binding = Binding(self.fmu, self.library)
        self._do_step = self.binding.function(self.DO_STEP, convert=True)
        self.state = "instantiated"

    def _create(self, unzip: str) -> FMU2Slave:
        """FMPy's instance of the unzipped FMU (``fmi2Instantiate``)."""
        self._callbacks = make_callbacks(self.fmu_log)
        fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzip,
                        modelIdentifier=self.model_identifier, instanceName=self.name)
        fmu.instantiate(callbacks=self._callbacks, loggingOn=True)
        return fmu

    def setup_experiment(self, start_time: float, stop_time: float | None,
                         tolerance: float | None = None) -> None:
        """``fmi2SetupExperiment`` (a relative tolerance only when one is given)."""
        self.time = start_time
        self.call("fmi2SetupExperiment", int(tolerance is not None),
                  0.0 if tolerance is None else tolerance, start_time,
                  int(stop_time is not None), 0.0 if stop_time is None else stop_time)

    def enter_initialization_mode(self) -> None:
        """``fmi2EnterInitializationMode``."""
        self.call("fmi2EnterInitializationMode")
        self.state = "initializing"

    def exit_initialization_mode(self) -> None:
        """``fmi?ExitInitializationMode``."""
        self.call(self.EXIT_INIT)
        self.state = "stepping"

    def do_step(self, t: float, h: float) -> None:
        """``fmi?DoStep(t, h)``; the time spent is added to :attr:`stats`."""
        self.time = t
        fmu_log = self.fmu_log
        mark, errors = fmu_log.count, fmu_log.errors
        t_wall = _time.perf_counter()
        status = self._step_call(t, h)
        self.stats.do_step += _time.perf_counter() - t_wall
        if self._step_needs_handling(status) and self.step_status(t, h, status, mark, errors):
            return
        self.time = t + h  # the master puts it on the exact grid after the step

    def _step_call(self, t: float, h: float) -> int:
        return self._do_step(self.component, t, h, 1)

    def _step_needs_handling(self, status: int) -> bool:
        return status != 0

    def step_status(self, t: float, h: float, status: int, mark: int, errors: int) -> bool:
        """Handle a status other than OK of ``fmi2DoStep(t, h)`` (``mark``, ``errors``: the
        log's counts before the call): True if the unit ended the simulation, else as
        :meth:`check_status`.

        A Discard with fmi2Terminated ends the run cleanly, unless the FMU logged an error
        with it (FMUs with pythonfmu's own binary report every failed step as a termination).
        """
        if status == 2 and self.fmu_log.errors == errors and self._termination_requested(t, h):
            return True
        self.check_status("fmi2DoStep", status, mark)
        return False

    def _termination_requested(self, t: float, h: float) -> bool:
        """After a Discard from fmi2DoStep: whether the FMU asks to end the simulation
        (``fmi2GetBooleanStatus(fmi2Terminated)``, FMI 2.0 §4.2.3); if so, note when."""
        flag = fmi2Boolean(0)
        if self.binding.function("fmi2GetBooleanStatus", convert=True)(
                self.component, _TERMINATED, ctypes.byref(flag)) or not flag.value:
            return False
        when = fmi2Real(t + h)
        if self.binding.function("fmi2GetRealStatus", convert=True)(
                self.component, _LAST_SUCCESSFUL_TIME, ctypes.byref(when)):
            when = fmi2Real(t + h)  # not answered: the step's end
        self.terminated = True
        self.last_successful_time = float(when.value)
        self.time = self.last_successful_time
        log.info("unit '%s' requested the end of the simulation at t = %.9g s", self.name,
                 self.time)
        return True

    def set_values(self, kind: str, vrs: list[int], values: list) -> None:
        """Set values of one FMI type (``"Real"``, ``"Integer"`` (also Enumeration),
        ``"Boolean"``, ``"String"``)."""
        n = len(vrs)
        if n == 0:
            return
        kind = CALL_KIND[kind]
        vr = (ctypes.c_uint * n)(*vrs)
        if kind == "String":
            values = [v.encode("utf-8") for v in values]
        buf = (C_TYPES[kind] * n)(*values)
        self.call(f"fmi2Set{kind}", vr, n, buf)

    def get_values(self, kind: str, vrs: list[int]) -> list:
        """Get values of one FMI type (Strings decoded from UTF-8)."""
        n = len(vrs)
        kind = CALL_KIND[kind]
        vr = (ctypes.c_uint * n)(*vrs)
        buf = (C_TYPES[kind] * n)()
        if n:
            self.call(f"fmi2Get{kind}", vr, n, buf)
        if kind == "String":
            return [b.decode("utf-8", "replace") if b else "" for b in buf]
        return list(buf)

    def close(self) -> None:
        """Terminate and free the instance as far as FMI 2.0 allows; never raises."""
        if self.fmu is None or self.state == "freed":
            if self.extraction is not None:
                self.extraction.release()
            return
        if self.failed_status >= 4:
            log.error("unit '%s' returned Fatal: it is not called again (not terminated, not "
                      "freed)", self.name)
            self.state = "abandoned"
            return
        if self.state == "stepping" and self.failed_status < 3:
            try:
                self.call("fmi2Terminate")
                self.state = "terminated"
            except Exception as exc:
                log.error("%s", exc)
                if self.failed_status >= 4:
                    self.state = "abandoned"
                    return
        try:
            self.fmu.freeInstance()
        except Exception as exc:
            log.error("unit '%s': fmi2FreeInstance failed: %s", self.name, exc)
        self.binding = None
        self.state = "freed"
        if self.extraction is not None:
            self.extraction.release()
