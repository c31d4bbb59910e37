"""Helpers that make a pythonfmu ``Fmi2Slave`` a thin, fast shell around a plain-Python core.

An FMU class declares its variables as *blocks*: a name, a length, a causality and a type.
Values live in one numpy array per block, so ``fmi2GetReal``/``fmi2SetReal`` over many value
references cost a dictionary look-up per reference, not a Python getter call per variable.

Parameters come from a ``params/*.toml`` file: :meth:`BlockSlave.add_parameter_file` makes
every entry an FMU parameter (``section.key``, vectors ``section.key[i]``) with the file's value
as start value, and :meth:`BlockSlave.resolve_parameters` turns the values the master set back
into a checked schema instance.

FMU modules ship this file in their resources (see :mod:`cosim.export.builder`); it must not import
anything outside the standard library, numpy, pythonfmu and the shipped ``params`` package.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import ClassVar

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability
from pythonfmu.enums import Fmi2Initial, Fmi2Status
from pythonfmu.variables import Boolean, Integer, Real, String

from quadcosim import params as _params


@dataclass(frozen=True)
class Block:
    """A vector of FMI scalars named ``name[1]..name[n]`` (or ``name`` when ``n is None``)."""

    name: str
    n: int | None
    causality: str  # "input", "output", "parameter", "local"
    kind: str = "Real"  # "Real", "Boolean", "Integer"
    description: str = ""
    unit: str = ""


_CAUSALITY = {
    "input": Fmi2Causality.input,
    "output": Fmi2Causality.output,
    "parameter": Fmi2Causality.parameter,
    "local": Fmi2Causality.local,
}
_TYPES = {"Real": (Real, np.float64), "Boolean": (Boolean, np.bool_),
          "Integer": (Integer, np.int64)}


class BlockSlave(Fmi2Slave):
    """Base class: registers :class:`Block` variables backed by numpy arrays.

    Subclasses call :meth:`add_block` in ``__init__`` (cheap: no heavy imports) and read/write
    ``self.values[name]`` (a numpy array, or a 1-element array for scalars) in their methods.
    String parameters are added with :meth:`add_string`.
    """

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        self.values: dict[str, np.ndarray] = {}
        self._slots: dict[int, tuple[np.ndarray, int]] = {}
        self._kinds: dict[int, str] = {}
        self._plans: dict[tuple, tuple] = {}
        self._quick: dict[tuple | None, tuple[list, tuple]] = {}
        self._strings: dict[str, str] = {}
        self.failed: str | None = None

    def add_block(self, block: Block, start, buffer: np.ndarray | None = None) -> None:
        """Register ``block`` with start value ``start``; its values live in ``buffer`` (a
        1-D array of the block's length and type, e.g. a view into a larger array) or in a new
        array."""
        cls, dtype = _TYPES[block.kind]
        n = 1 if block.n is None else block.n
        if buffer is None:
            arr = np.zeros(n, dtype=dtype)
        elif not isinstance(buffer, np.ndarray) or buffer.shape != (n,) \
                or buffer.dtype != dtype:
            raise ValueError(f"block {block.name!r}: buffer of shape "
                             f"{getattr(buffer, 'shape', None)} and type "
                             f"{getattr(buffer, 'dtype', type(buffer).__name__)}, expected "
                             f"({n},) {np.dtype(dtype)}")
        elif not buffer.flags.c_contiguous or not buffer.flags.writeable:
            # the FMU binary reads and writes the elements in place: a strided view would
            # have it touch the wrong elements, a read-only one must not be written
            raise ValueError(f"block {block.name!r}: buffer of strides {buffer.strides} "
                             f"({'read-only' if not buffer.flags.writeable else 'not contiguous'}"
                             f"); pass a contiguous writable array (e.g. a slice a[i:j] of a "
                             f"1-D array), or none")
        else:
            arr = buffer
        arr[:] = start
        # get/set plans work on the root array, so blocks that share one merge into one slice
        root, offset = arr, 0
        base = arr.base
        if isinstance(base, np.ndarray) and base.ndim == 1 and base.dtype == arr.dtype \
                and base.flags.c_contiguous:
            start_byte = arr.ctypes.data - base.ctypes.data
            if 0 <= start_byte and start_byte % arr.itemsize == 0 \
                    and start_byte // arr.itemsize + n <= base.shape[0]:
                root, offset = base, start_byte // arr.itemsize
        self.values[block.name] = arr
        causality = _CAUSALITY[block.causality]
        extra = {}
        if block.causality == "parameter":
            extra = {"variability": Fmi2Variability.fixed, "initial": Fmi2Initial.exact}
        elif block.causality == "output":
            extra = {"variability": Fmi2Variability.discrete if block.kind != "Real"
                     else Fmi2Variability.continuous}
        elif block.causality == "input" and block.kind != "Real":
            extra = {"variability": Fmi2Variability.discrete}
        for i in range(n):
            name = block.name if block.n is None else f"{block.name}[{i + 1}]"
            var = cls(name, causality=causality, description=block.description or None,
                      getter=(lambda a=arr, k=i: a[k]),
                      setter=(lambda v, a=arr, k=i: a.__setitem__(k, v)), **extra)
            if block.unit and block.kind == "Real":
                var.unit = block.unit if hasattr(var, "unit") else None
            self.register_variable(var, nested=False)
            self._slots[var.value_reference] = (root, offset + i)
            self._kinds[var.value_reference] = block.kind

    @staticmethod
    def shared_buffers(blocks) -> dict[str, np.ndarray]:
        """One array per (kind, causality) of ``blocks``, cut into a view per block (name ->
        view, for ``add_block(..., buffer=)``): a master's get/set of those variables then
        copies one slice instead of one per block."""
        groups: dict[tuple[str, str], list[Block]] = {}
        for b in blocks:
            groups.setdefault((b.kind, b.causality), []).append(b)
        views: dict[str, np.ndarray] = {}
        for (kind, _), members in groups.items():
            sizes = [1 if b.n is None else b.n for b in members]
            root = np.zeros(sum(sizes), dtype=_TYPES[kind][1])
            k = 0
            for b, n in zip(members, sizes, strict=True):
                views[b.name] = root[k:k + n]
                k += n
        return views

    def add_parameter_file(self, path, schema: type) -> None:
        """Register every entry of the parameter file ``path`` (schema ``schema``)."""
        self._param_file, self._param_schema = path, schema
        defaults = _params.flatten(_params.load(path, schema))
        docs = _params.docs(path)
        meta = _params.leaf_metadata(schema)
        self._param_names: list[str] = []
        self._vector_params: set[str] = set()
        for key, value in defaults.items():
            if isinstance(value, str):
                self.add_string(key, value, docs.get(key, ""))
            else:
                n = len(value) if isinstance(value, tuple) else None
                if n is not None:
                    self._vector_params.add(key)
                kind = "Boolean" if isinstance(value, bool) else (
                    "Integer" if isinstance(value, int) else "Real")
                self.add_block(Block(key, n, "parameter", kind=kind,
                                     description=docs.get(key, ""),
                                     unit=meta[key]["unit"]), value)
            self._param_names.append(key)

    def resolve_parameters(self):
        """The parameter file with the values set through FMI applied and checked.

        Raises
        ------
        params.ParameterError
            Naming this instance, the parameter, the value and what was expected.
        """
        overrides: dict[str, object] = {}
        for key in self._param_names:
            if key in self._strings:
                overrides[key] = self._strings[key]
            elif key in self._vector_params:
                overrides[key] = [x.item() for x in self.values[key]]
            else:
                overrides[key] = self.values[key][0].item()
        base = _params.load(self._param_file, self._param_schema)
        return _params.replace(base, overrides, source=f"FMU instance {self.instance_name!r}")

    def shipped_file(self, relative: str, fallback):
        """A file from this FMU's ``resources/`` (e.g. ``params/mech.toml``), else ``fallback``
        (the repository's copy, used when pythonfmu instantiates the class at build time)."""
        if self.resources:
            p = Path(self.resources) / relative
            if p.exists():
                return p
        return fallback

    def add_string(self, name: str, start: str, description: str = "") -> None:
        self._strings[name] = start
        var = String(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                     initial=Fmi2Initial.exact, description=description or None,
                     getter=lambda: self._strings[name],
                     setter=lambda v: self._strings.__setitem__(name, v))
        self.register_variable(var, nested=False)

    # fast vectorised accessors: pythonfmu calls these with a list of value references; the
    # list is turned once into a plan of contiguous (array, start, stop) slices and cached
    def _plan(self, vrs, kind: str) -> tuple:
        # fast path: a master asks for the same lists every step; compare the list itself
        # (cheaper than hashing a tuple of it) with the one last seen for its length and ends
        quick = (kind, len(vrs), vrs[0], vrs[-1]) if vrs else None
        hit = self._quick.get(quick)
        if hit is not None and hit[0] == vrs:
            return hit[1]
        key = (kind, tuple(vrs))
        plan = self._plans.get(key)
        if plan is not None:
            self._quick[quick] = (list(vrs), plan)
            return plan
        segments: list[list] = []
        for vr in key[1]:
            slot = self._slots.get(vr)
            if slot is None or self._kinds[vr] != kind:
                return None  # not all in blocks: pythonfmu's getters and setters
            arr, i = slot
            last = segments[-1] if segments else None
            if last is not None and last[0] is arr and last[2] == i:
                last[2] = i + 1
            else:
                segments.append([arr, i, i + 1])
        plan = self._plans[key] = tuple((a, b, c) for a, b, c in segments)
        self._quick[quick] = (list(vrs), plan)
        return plan

    _GETTERS: ClassVar[dict] = {"Real": Fmi2Slave.get_real, "Boolean": Fmi2Slave.get_boolean,
                "Integer": Fmi2Slave.get_integer}
    _SETTERS: ClassVar[dict] = {"Real": Fmi2Slave.set_real, "Boolean": Fmi2Slave.set_boolean,
                "Integer": Fmi2Slave.set_integer}

    def _get(self, vrs, kind):
        plan = self._plan(vrs, kind)
        if plan is None:
            return self._GETTERS[kind](self, vrs)
        out: list = []
        for arr, a, b in plan:
            out += arr[a:b].tolist()
        return out

    def _set(self, vrs, values, kind):
        plan = self._plan(vrs, kind)
        if plan is None:
            self._SETTERS[kind](self, vrs, values)
            return
        k = 0
        for arr, a, b in plan:
            arr[a:b] = values[k:k + b - a]
            k += b - a

    def get_real(self, vrs):
        return self._get(vrs, "Real")

    def get_boolean(self, vrs):
        return self._get(vrs, "Boolean")

    def get_integer(self, vrs):
        return self._get(vrs, "Integer")

    def set_real(self, vrs, values):
        self._set(vrs, values, "Real")

    def set_boolean(self, vrs, values):
        self._set(vrs, values, "Boolean")

    def set_integer(self, vrs, values):
        self._set(vrs, values, "Integer")

    def fail(self, message: str, fatal: bool = False) -> bool:
        """Log ``message`` as an FMI error and remember that this instance has failed."""
        self.failed = message
        self.log(message, Fmi2Status.fatal if fatal else Fmi2Status.error)
        return False
