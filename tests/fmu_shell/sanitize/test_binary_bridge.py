"""The bridge of our FMU binary (``fmu_shell/binary/bridge.c``, ``MODEL_python.so``) called
directly through its interface (``bridge.h``) from this process, with an allocator that counts:

* an operation code or a number of arguments the interface does not have is Error with one
  line naming them, never a dropped argument;
* the value tables the Python side hands over are held to ``qc_interface.h`` before anything is
  copied (lengths, codes, addresses, groups, version): each malformed one is refused by name,
  nothing is read beyond the bytes given, nothing is kept;
* the site directories of ``python.cfg`` are split at ':' without ``strtok`` (empty entries
  skipped, each directory added once, none already on ``sys.path`` again);
* Int64 values pass with all 64 bits, strings that are not UTF-8 are refused, and every string
  the bridge hands out is allocated with the host's allocator (and given back).
"""

from __future__ import annotations

import ctypes
import importlib
import shutil
import sys
from ctypes import (
    CFUNCTYPE,
    POINTER,
    Structure,
    c_char_p,
    c_double,
    c_int,
    c_int64,
    c_size_t,
    c_uint32,
    c_void_p,
)
from pathlib import Path

import pytest
from quadcosim.fmu_shell import bridge_interface as qci
from quadcosim.fmu_shell import host

ALLOC = CFUNCTYPE(c_void_p, c_size_t)
RELEASE = CFUNCTYPE(None, c_void_p)
LOG = CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)


class Host(Structure):
    _fields_ = (("version", c_uint32), ("size", c_uint32), ("alloc", ALLOC),
                ("release", RELEASE), ("fail_point", c_void_p))


class Tables(Structure):
    _fields_ = (("n", c_size_t), ("scalar", c_void_p), ("name", POINTER(c_char_p)),
                ("name_block", c_void_p), ("ncategory", c_size_t),
                ("category", POINTER(c_char_p)), ("category_block", c_void_p),
                ("ngroup", c_size_t), ("group", c_void_p))


def _api_type():
    fn = CFUNCTYPE
    return type("Api", (Structure,), {"_fields_": (
        ("version", c_uint32), ("size", c_uint32), ("tables_size", c_uint32),
        ("host_size", c_uint32),
        ("init", fn(c_int, POINTER(Host), c_char_p, c_size_t)),
        ("running", fn(c_int)),
        ("start", c_void_p),
        ("create", fn(c_void_p, c_char_p, c_char_p, c_char_p, c_char_p, c_int, c_char_p,
                      POINTER(Tables), c_char_p, c_size_t)),
        ("tables", fn(c_int, c_void_p, POINTER(Tables), c_char_p, LOG, c_void_p)),
        ("call", fn(c_int, c_void_p, c_int, c_int, POINTER(c_double), c_char_p, LOG, c_void_p)),
        ("do_step", fn(c_int, c_void_p, c_double, c_double, POINTER(c_int), c_char_p, LOG,
                       c_void_p)),
        ("get", fn(c_int, c_void_p, c_int, POINTER(c_uint32), c_size_t, c_void_p, c_char_p, LOG,
                   c_void_p)),
        ("set", fn(c_int, c_void_p, c_int, POINTER(c_uint32), c_size_t, c_void_p, c_char_p, LOG,
                   c_void_p)),
        ("state_get", c_void_p), ("state_set", c_void_p), ("state_free", c_void_p),
        ("state_serialize", c_void_p), ("state_deserialize", c_void_p),
        ("destroy", fn(None, c_void_p)))})


Api = _api_type()
libc = ctypes.CDLL(None)
libc.malloc.restype = c_void_p
libc.malloc.argtypes = (c_size_t,)
libc.free.argtypes = (c_void_p,)


class Bridge:
    """A private copy of QcStatusPy's MODEL_python.so (its statics are its own), lent an
    allocator that counts the blocks it hands out and gets back."""

    def __init__(self, status_py, tmp: Path) -> None:
        _, d = status_py
        self.resources = str(Path(d) / "resources")
        lib = tmp / "bridge_copy.so"
        shutil.copy(Path(d) / "binaries" / "linux64" / "QcStatusPy_python.so", lib)
        self.lib = ctypes.CDLL(str(lib))
        self.lib.qcb_api.restype = POINTER(Api)
        self.api = self.lib.qcb_api().contents
        assert self.api.version == qci.VERSION
        self.live = 0
        self.log: list[tuple[int, str]] = []
        self._alloc = ALLOC(self._on_alloc)
        self._release = RELEASE(self._on_release)
        self._log = LOG(lambda ctx, status, cat, msg: self.log.append((status, msg.decode())))
        self.host = Host(qci.VERSION, ctypes.sizeof(Host), self._alloc, self._release, None)
        err = ctypes.create_string_buffer(512)
        assert self.api.init(ctypes.byref(self.host), err, 512) == 0, err.value

    def _on_alloc(self, n: int) -> int | None:
        p = libc.malloc(n)
        self.live += p is not None
        return p

    def _on_release(self, p) -> None:
        if p:
            self.live -= 1
            libc.free(p)

    def create(self, site: bytes = b"") -> tuple[int | None, Tables, str]:
        t = Tables()
        err = ctypes.create_string_buffer(2048)
        module = (Path(self.resources) / "slavemodule.txt").read_text().strip().encode()
        h = self.api.create(self.resources.encode(), module, b"QcStatusPy",
                            b"bridge", 0, site, ctypes.byref(t), err, 2048)
        return h, t, err.value.decode()

    def release_tables(self, t: Tables) -> None:
        for field in ("scalar", "name", "name_block", "category", "category_block", "group"):
            p = getattr(t, field)
            self._on_release(ctypes.cast(p, c_void_p).value if p else None)

    def close(self, h, t) -> None:
        if h:
            self.api.destroy(h)
        self.release_tables(t)


@pytest.fixture
def bridge(status_py, tmp_path):
    b = Bridge(status_py, tmp_path)
    yield b
    assert b.live == 0  # every block the bridge took is given back


def test_operations_and_argument_counts_beyond_the_interface(bridge):
    h, t, err = bridge.create()
    assert h, err
    args = (c_double * 9)(*range(9))
    assert bridge.api.call(h, qci.OP_SETUP_EXPERIMENT, 9, args, b"fmi2SetupExperiment",
                           bridge._log, None) == qci.STATUS_ERROR
    assert bridge.log[-1] == (3, "fmi2SetupExperiment: operation 0 with 9 arguments: the "
                                 "Python/C interface takes 0..5")
    assert bridge.api.call(h, 99, 0, None, b"fmi2Reset", bridge._log, None) == 3
    assert "operation 99 is none of the Python/C interface's (0..4)" in bridge.log[-1][1]
    assert bridge.api.call(h, qci.OP_SETUP_EXPERIMENT, 2, None, b"x", bridge._log, None) == 3
    assert "with 2 arguments but none given" in bridge.log[-1][1]
    # the Python side holds the count of each operation too
    assert bridge.api.call(h, qci.OP_SETUP_EXPERIMENT, 3, args, b"x", bridge._log, None) == 3
    assert "operation 0 with 3 arguments is none of the Python/C interface's" \
        in bridge.log[-1][1]
    assert bridge.api.call(h, qci.OP_SETUP_EXPERIMENT, 5, (c_double * 5)(0, 1, 1, 0, 0), b"x",
                           bridge._log, None) == qci.STATUS_OK
    bridge.close(h, t)


def own_host(status_py):
    """The unit's own ``fmu_shell.host`` (``quadcosim_<hex>.fmu_shell.host``, from its
    resources): the module the bridge calls, not this checkout's."""
    resources = str(Path(status_py[1]) / "resources")
    package = (Path(resources) / "slavemodule.txt").read_text().strip().partition(".")[0]
    if resources not in sys.path:
        sys.path.insert(0, resources)
    return importlib.import_module(f"{package}.fmu_shell.host")


def _genuine_tables(status_py):
    resources = str(Path(status_py[1]) / "resources")
    module = (Path(resources) / "slavemodule.txt").read_text().strip()
    own = own_host(status_py)
    cls = own.load_slave_class(resources, module, "QcStatusPy")
    return own.SlaveHost(cls, "t", resources, False).tables()


def _scalar(tables, k: int, **changes) -> bytes:
    names = [f for f, _, _ in qci.RECORDS["QciScalar"][1]]
    rec = dict(zip(names, host.SCALAR.unpack_from(tables[1], k * host.SCALAR.size),
                   strict=True))
    rec.update(changes)
    out = bytearray(tables[1])
    host.SCALAR.pack_into(out, k * host.SCALAR.size, *(rec[n] for n in names))
    return bytes(out)


BAD_TABLES = {
    "version": (lambda t: (2, *t[1:]), "interface version 2; this binary reads version 3"),
    "no-tuple": (lambda t: list(t), "returned no (version, scalars"),
    "str-scalars": (lambda t: (t[0], "x", *t[2:]), "TypeError"),
    "cut-record": (lambda t: (t[0], t[1][:-1], *t[2:]), "not whole records of 16"),
    "few-names": (lambda t: (t[0], t[1], t[2].rsplit(b"\0", 2)[0] + b"\0", *t[3:]),
                  "5 variable names for 6 scalars"),
    "no-nul": (lambda t: (t[0], t[1], t[2][:-1], *t[3:]), "do not end with a NUL byte"),
    "type": (lambda t: (t[0], _scalar(t, 2, type=9), *t[2:]),
             "scalar 2 (y): its type code is none of the Python/C interface's"),
    "flags": (lambda t: (t[0], _scalar(t, 1, flags=0x40), *t[2:]), "its flags code is none"),
    "address-no-element": (lambda t: (t[0], _scalar(t, 4, address=4096), *t[2:]),
                           "scalar 4 (label) has an address or flags but no element type"),
    "wrong-element": (lambda t: (t[0], _scalar(t, 1, element=qci.ELEM_F64), *t[2:]),
                      "scalar 1 (mode) has an element type its variable type cannot have"),
    "unaligned": (lambda t: (t[0], _scalar(t, 0, address=4097), *t[2:]),
                  "scalar 0 (u) has an element type but no (aligned) address"),
    "groups-gap": (lambda t: (t[0], t[1], t[2], t[3], t[4][8:]), "does not follow scalar 0"),
    "groups-short": (lambda t: (t[0], t[1], t[2], t[3], t[4][:-8]),
                     "the FMI 3.0 variables cover 5 of 6 scalars"),
}


@pytest.mark.parametrize("case", list(BAD_TABLES))
def test_malformed_value_tables_are_refused_by_name(bridge, status_py, monkeypatch, case):
    genuine = _genuine_tables(status_py)
    change, message = BAD_TABLES[case]
    monkeypatch.setattr(own_host(status_py).SlaveHost, "tables", lambda self: change(genuine))
    h, t, err = bridge.create()
    assert not h
    assert err.startswith("reading the FMU's variables: "), err
    assert message in err, err
    assert t.n == 0 and not t.scalar  # nothing half-made handed over
    bridge.close(h, t)


def test_site_directories_are_split_without_strtok(bridge, tmp_path):
    a, b = tmp_path / "site a", tmp_path / "site_b"
    a.mkdir()
    b.mkdir()
    before = list(sys.path)
    try:
        site = f"{a}::{b}:".encode()
        for _ in range(2):  # the second time changes nothing
            h, t, err = bridge.create(site)
            assert h, err
            bridge.close(h, t)
            added = [p for p in sys.path if p not in before and p != bridge.resources]
            assert added == [str(a), str(b)], added
        assert "" not in sys.path[len(before):]
    finally:
        sys.path[:] = before


def test_int64_and_strings_through_the_bridge(bridge, status_py):
    md, _ = status_py
    vr = {v.name: v.valueReference for v in md.modelVariables}
    h, t, err = bridge.create()
    assert h, err
    refs = (c_uint32 * 1)(vr["mode"])
    value = (c_int64 * 1)(2**40 + 1)
    assert bridge.api.set(h, qci.TYPE_INTEGER, refs, 1, value, b"fmi3SetInt64", bridge._log,
                          None) == 0
    back = (c_int64 * 1)()
    assert bridge.api.get(h, qci.TYPE_INTEGER, refs, 1, back, b"fmi3GetInt64", bridge._log,
                          None) == 0
    assert back[0] == 2**40 + 1
    # a string that is not UTF-8 never becomes a str (the instance layer refuses it first)
    label = (c_uint32 * 1)(vr["label"])
    assert bridge.api.set(h, qci.TYPE_STRING, label, 1, (c_char_p * 1)(b"ab\xff"),
                          b"fmi2SetString", bridge._log, None) == 3
    assert "fmi2SetString: UnicodeDecodeError" in bridge.log[-1][1]
    out = (c_char_p * 1)()
    live = bridge.live
    assert bridge.api.get(h, qci.TYPE_STRING, label, 1, out, b"fmi2GetString", bridge._log,
                          None) == 0
    assert out[0] == b"start" and bridge.live == live + 1  # the host's allocator made it
    bridge._on_release(ctypes.cast(out, POINTER(c_void_p))[0])
    bridge.close(h, t)
