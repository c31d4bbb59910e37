"""An FMI 3.0 model description as the master sees every FMU: one scalar per element.

The master, its checks, connections, start values, events and results work on scalars named
as FMI 2.0 names them. An FMI 3.0 array ``q`` of 18 Float64 is seen as the 18 elements
``q[1]`` .. ``q[18]`` (FMI 3.0 structured names, 1-based; ``a[i,j]`` for more dimensions, row
major), so ``plant.q[3]`` of an FMI 3.0 plant connects to ``controller.q[3]`` of an FMI 2.0
controller, automatic connections match by name across versions, and ``results.csv`` names an
array's elements ``name[i]`` as for FMI 2.0 FMUs. :class:`Element` carries, besides the FMI 2.0
attributes the master reads (``name``, ``type``, ``causality``, ``variability``, ``initial``,
``start``, ``valueReference``: a number unique per element), where the element lives: the
FMI 3.0 value reference of its variable, its position and the variable's FMI 3.0 type.

Supported: co-simulation FMUs with variables of every FMI 3.0 type but Clock: Float64 and
Float32 (the master's type Real; a Float32 held as the float64 of its value), Int8 .. UInt64
(Integer; held as int64, UInt64 as uint64, every value exact), Enumeration (Enumeration, its
items from its ``declaredType``; accessed with fmi3GetInt64/fmi3SetInt64), Boolean, String and
Binary (bytes), arrays of fixed size; arrays sized by structural parameters have the size of
the parameters' start values (the master never enters Configuration Mode, and refuses to set
a structural parameter). A Binary start value (hex text in the model description) is read into
bytes here. Refused in one line each, naming the variable: Clock variables and clocked ones,
a Binary start value that is not hex, and FMUs without a co-simulation interface.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Any

from quadcosim.cosim.errors import ConfigError

#: FMI 3.0 type -> the master's type of its elements: the FMI 2.0 type whose connections,
#: start values and checks it shares (Binary has none in FMI 2.0: it is its own)
LOGICAL = {"Float64": "Real", "Float32": "Real", "Int8": "Integer", "UInt8": "Integer",
           "Int16": "Integer", "UInt16": "Integer", "Int32": "Integer", "UInt32": "Integer",
           "Int64": "Integer", "UInt64": "Integer", "Enumeration": "Enumeration",
           "Boolean": "Boolean", "String": "String", "Binary": "Binary"}
#: FMI 3.0 type -> the type of the fmi3Get/fmi3Set functions that access it
CALL_TYPE3 = {t: ("Int64" if t == "Enumeration" else t) for t in LOGICAL}


@dataclass
class Element:
    """One scalar of an FMI 3.0 variable, with the attributes the master reads."""

    name: str
    type: str
    causality: str
    variability: str
    initial: str | None
    start: Any
    valueReference: int  # noqa: N815 - FMPy's spelling, read by the master
    description: str | None
    fmi3_vr: int
    element: int
    size: int
    fmi3_type: str
    declaredType: Any = None  # noqa: N815 - FMPy's spelling
    unit: str | None = None


@dataclass
class Dependency:
    """``ModelStructure/Output`` of one element: the elements it depends on (None: all)."""

    variable: Element
    dependencies: list[Element] | None


@dataclass
class ElementDescription:
    """An FMI 3.0 description seen element by element (FMPy's ``ModelDescription`` fields the
    master reads); ``original`` is FMPy's own."""

    original: Any
    modelVariables: list[Element]  # noqa: N815
    outputs: list[Dependency]
    arrays: dict[int, list[Element]] = field(default_factory=dict)
    #: FMI 3.0 variable name -> its elements
    named: dict[str, list[Element]] = field(default_factory=dict)

    def __getattr__(self, name: str) -> Any:  # fmiVersion, guid, coSimulation, ...
        return getattr(self.original, name)


def _starts(v: Any, n: int) -> list[Any]:
    raw = v.start
    if raw is None:
        return [None] * n
    values = raw if isinstance(raw, list | tuple) else (str(raw).split() if n > 1 else [raw])
    if len(values) != n:
        return [values[0] if values else None] * n
    return list(values)


def _binary_start(v: Any, start: Any, unit: str) -> bytes | None:
    """A Binary start value (xs:hexBinary text) as bytes."""
    if start is None or isinstance(start, bytes):
        return start
    try:
        return bytes.fromhex(str(start))
    except ValueError:
        raise ConfigError(f"unit '{unit}': FMI 3.0 Binary variable {v.name!r}: start value "
                          f"{start!r} is not hex text (two hex digits a byte)") from None


def _shape(v: Any, by_vr: dict[int, Any], unit: str) -> list[int]:
    """The array's dimensions: fixed ones, and those of structural parameters at their start
    values (the master never enters Configuration Mode to change them)."""
    dims = []
    for d in v.dimensions or ():
        size = d.start
        if size is None and d.valueReference is not None:
            param = by_vr.get(d.valueReference)
            size = None if param is None else param.start
        if size is None:
            raise ConfigError(f"unit '{unit}': FMI 3.0 variable {v.name!r}: a dimension "
                              f"without a size (structural parameter vr {d.valueReference} "
                              "unknown or without a start value)")
        dims.append(int(str(size).split()[0]))
    return dims


def _element_names(name: str, shape: list[int]) -> list[str]:
    if not shape:
        return [name]
    return [f"{name}[{','.join(str(i + 1) for i in idx)}]"
            for idx in itertools.product(*(range(n) for n in shape))]


def element_view(md: Any, unit: str = "?") -> ElementDescription:
    """The elements of FMI 3.0 description ``md``.

    Raises
    ------
    ConfigError
        For what the master does not run (see the module docstring).
    """
    elements: list[Element] = []
    arrays: dict[int, list[Element]] = {}
    by_vr = {v.valueReference: v for v in md.modelVariables}
    for v in md.modelVariables:
        if v.type not in LOGICAL:
            raise ConfigError(f"unit '{unit}': FMI 3.0 variable {v.name!r} is a {v.type}; the "
                              f"master exchanges {', '.join(LOGICAL)} variables")
        if getattr(v, "clocks", None):
            raise ConfigError(f"unit '{unit}': FMI 3.0 variable {v.name!r} is clocked; clocks "
                              "are not supported")
        shape = _shape(v, by_vr, unit)
        n = math.prod(shape) if shape else 1
        names = _element_names(v.name, shape)
        own = []
        for k, (nm, start) in enumerate(zip(names, _starts(v, n), strict=True)):
            if v.type == "Binary":
                start = _binary_start(v, start, unit)
            e = Element(name=nm, type=LOGICAL[v.type], causality=v.causality,
                        variability=v.variability, initial=v.initial, start=start,
                        valueReference=len(elements), description=v.description,
                        fmi3_vr=v.valueReference, element=k, size=n, fmi3_type=v.type,
                        declaredType=v.declaredType, unit=getattr(v, "unit", None))
            elements.append(e)
            own.append(e)
        arrays[v.valueReference] = own
    by_vr = {id(v): arrays[v.valueReference] for v in md.modelVariables}
    outputs = []
    for u in md.outputs:
        deps = None if u.dependencies is None else [
            e for d in u.dependencies for e in by_vr[id(d)]]
        outputs += [Dependency(e, deps) for e in by_vr[id(u.variable)]]
    named = {v.name: arrays[v.valueReference] for v in md.modelVariables}
    return ElementDescription(md, elements, outputs, arrays, named)
