"""What a built binary links against and what it exports, read from its own headers.

No tool is run (no ``ldd``, which executes code of the binary's loader, and no ``readelf``):
the ELF dynamic section and symbol table, and the PE import, delay-import and export
directories are parsed here with :mod:`struct`.

* :func:`read_binary` -> :class:`Linkage`: the format, the machine, the libraries the binary
  needs (ELF ``DT_NEEDED``; PE imported and delay-loaded DLLs, with the functions taken from
  each) and the functions it exports (ELF: defined global/weak symbols of default or protected
  visibility in ``.dynsym``; PE: the export directory's names).
* :func:`allowed_imports` checks the libraries against what an FMU binary of ours may need:
  libc and libm on Linux, KERNEL32 and the C runtime (``msvcrt.dll`` or ``api-ms-win-crt-*``)
  on Windows.

Only 64-bit binaries (ELF64 of either byte order, PE32+) are read: the ones we ship.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass, field
from pathlib import Path

__all__ = ["BinaryFormatError", "Linkage", "allowed_imports", "glibc_needed", "read_binary",
           "read_elf_bytes", "strip_absolute_runpath"]

#: ELF e_machine and PE Machine values of the machines we build for
ELF_MACHINES = {62: "x86_64", 183: "aarch64"}
PE_MACHINES = {0x8664: "x86_64", 0xAA64: "aarch64"}

#: libraries an FMU binary of ours may need
LINUX_ALLOWED = re.compile(r"^(libc\.so\.6|libm\.so\.6)$")
WINDOWS_ALLOWED = re.compile(r"^(kernel32\.dll|msvcrt\.dll|api-ms-win-crt-[a-z0-9-]+\.dll)$",
                             re.IGNORECASE)


class BinaryFormatError(ValueError):
    """The file is not a 64-bit ELF or PE binary, or its headers are inconsistent."""


@dataclass
class Linkage:
    """What :func:`read_binary` found."""

    path: Path
    #: "elf" or "pe"
    format: str
    #: "x86_64", "aarch64" (or "unknown machine N")
    machine: str
    #: needed libraries in the order the binary names them (PE: imports, then delay-loaded)
    needed: list[str] = field(default_factory=list)
    #: PE only: library -> the functions imported from it (by name, or "#ordinal")
    imported_functions: dict[str, list[str]] = field(default_factory=dict)
    #: exported function (and data) names, sorted
    exports: list[str] = field(default_factory=list)
    #: ELF only: the entries of DT_RUNPATH and DT_RPATH, in order
    runpath: list[str] = field(default_factory=list)
    #: ELF only: the symbol versions it needs (.gnu.version_r), e.g. "GLIBC_2.14"
    versions: list[str] = field(default_factory=list)


def read_binary(path: str | Path) -> Linkage:
    """Read ``path``'s format, machine, needed libraries and exports."""
    p = Path(path)
    data = p.read_bytes()
    if data[:4] == b"\x7fELF":
        return _read_elf(p, data)
    if data[:2] == b"MZ":
        return _read_pe(p, data)
    raise BinaryFormatError(f"{p}: neither ELF nor PE")


def read_elf_bytes(data: bytes, name: str) -> Linkage:
    """:func:`read_binary` of an ELF file's bytes (a zip member), ``name`` for messages."""
    return _read_elf(Path(name), data)


def allowed_imports(link: Linkage) -> list[str]:
    """The needed libraries that an FMU binary of ours must not need ([] when clean)."""
    allowed = LINUX_ALLOWED if link.format == "elf" else WINDOWS_ALLOWED
    return [lib for lib in link.needed if not allowed.match(lib)]


# ------------------------------------------------------------------------------------ ELF

def _cstring(data: bytes, offset: int, what: str) -> str:
    if not 0 <= offset < len(data):
        raise BinaryFormatError(f"{what}: string offset {offset} outside the file")
    end = data.find(b"\0", offset)
    if end < 0:
        raise BinaryFormatError(f"{what}: unterminated string at {offset}")
    return data[offset:end].decode("utf-8", errors="replace")


def _unpack(fmt: str, data: bytes, offset: int, what: str) -> tuple:
    size = struct.calcsize(fmt)
    if offset < 0 or offset + size > len(data):
        raise BinaryFormatError(f"{what}: header at {offset} runs past the end of the file")
    return struct.unpack_from(fmt, data, offset)


def _read_elf(path: Path, data: bytes) -> Linkage:
    what = str(path)
    ei_class, ei_data = data[4], data[5]
    if ei_class != 2:
        raise BinaryFormatError(f"{what}: not a 64-bit ELF (class {ei_class})")
    if ei_data not in (1, 2):
        raise BinaryFormatError(f"{what}: unknown ELF byte order {ei_data}")
    e = "<" if ei_data == 1 else ">"
    (_type, machine, _version, _entry, phoff, shoff, _flags, _ehsize, phentsize, phnum,
     shentsize, shnum, _shstrndx) = _unpack(e + "HHIQQQIHHHHHH", data, 16, what)
    link = Linkage(path, "elf", ELF_MACHINES.get(machine, f"unknown machine {machine}"))

    # program headers: the dynamic segment and the loaded ones (to map addresses to offsets)
    loads, dynamic = [], None
    for i in range(phnum):
        (p_type, _pf, p_offset, p_vaddr, _pa, p_filesz, _memsz, _align) = _unpack(
            e + "IIQQQQQQ", data, phoff + i * phentsize, what)
        if p_type == 1:  # PT_LOAD
            loads.append((p_vaddr, p_offset, p_filesz))
        elif p_type == 2:  # PT_DYNAMIC
            dynamic = (p_offset, p_filesz)

    def file_offset(vaddr: int) -> int:
        for start, off, size in loads:
            if start <= vaddr < start + size:
                return off + vaddr - start
        raise BinaryFormatError(f"{what}: address {vaddr:#x} is in no loaded segment")

    if dynamic is not None:
        needed_offsets, runpath_offsets, strtab = [], [], None
        off, size = dynamic
        for k in range(size // 16):
            tag, val = _unpack(e + "qQ", data, off + 16 * k, what)
            if tag == 0:  # DT_NULL
                break
            if tag == 1:  # DT_NEEDED
                needed_offsets.append(val)
            elif tag == 5:  # DT_STRTAB
                strtab = file_offset(val)
            elif tag in (15, 29):  # DT_RPATH, DT_RUNPATH
                runpath_offsets.append(val)
        if (needed_offsets or runpath_offsets) and strtab is None:
            raise BinaryFormatError(f"{what}: DT_NEEDED without DT_STRTAB")
        link.needed = [_cstring(data, strtab + n, what) for n in needed_offsets]
        link.runpath = [entry for n in runpath_offsets
                        for entry in _cstring(data, strtab + n, what).split(":") if entry]

    # the dynamic symbol table: what the binary exports
    sections = [_unpack(e + "IIQQQQIIQQ", data, shoff + i * shentsize, what)
                for i in range(shnum)] if shoff else []
    exports = set()
    for sh in sections:
        (_name, sh_type, _fl, _addr, sh_offset, sh_size, sh_link, _info, _al, sh_entsize) = sh
        if sh_type != 11:  # SHT_DYNSYM
            continue
        if not 0 <= sh_link < len(sections):
            raise BinaryFormatError(f"{what}: .dynsym links to no string table")
        str_off = sections[sh_link][4]
        for k in range(sh_size // (sh_entsize or 24)):
            st_name, st_info, st_other, st_shndx, _value, _size = _unpack(
                e + "IBBHQQ", data, sh_offset + k * (sh_entsize or 24), what)
            bind, kind, vis = st_info >> 4, st_info & 15, st_other & 3
            if st_shndx != 0 and bind in (1, 2) and vis in (0, 3) and kind in (1, 2):
                exports.add(_cstring(data, str_off + st_name, what))
    link.exports = sorted(exports)
    versions = set()
    for sh in sections:
        (_name, sh_type, _fl, _addr, sh_offset, _size, sh_link, sh_info, _al, _es) = sh
        if sh_type != 0x6FFFFFFE or not 0 <= sh_link < len(sections):  # SHT_GNU_verneed
            continue
        str_off, k = sections[sh_link][4], sh_offset
        for _ in range(sh_info):  # Elf64_Verneed records, each with its Elf64_Vernaux
            _ver, cnt, _file, aux, nxt = _unpack(e + "HHIII", data, k, what)
            a = k + aux
            for _ in range(cnt):
                _hash, _flags, _other, name, anext = _unpack(e + "IHHII", data, a, what)
                versions.add(_cstring(data, str_off + name, what))
                a += anext
            if not nxt:
                break
            k += nxt
    link.versions = sorted(versions)
    return link


def glibc_needed(links: list[Linkage]) -> tuple[int, ...]:
    """The highest ``GLIBC_x.y`` symbol version the binaries need, as ``(x, y)``: the oldest
    glibc they run on (``()`` when none names one)."""
    found = [tuple(int(n) for n in v[6:].split(".")) for link in links for v in link.versions
             if re.fullmatch(r"GLIBC_\d+(\.\d+)*", v)]
    return max(found, default=())


def strip_absolute_runpath(data: bytes, what: str = "ELF file") -> bytes:
    """``data`` (a 64-bit little-endian ELF file) without the DT_RUNPATH/DT_RPATH entries
    that are absolute paths: ``$ORIGIN``-relative ones stay. A tag left with no entry is
    taken out of the dynamic section (the later tags move up); every removed path's bytes in
    the string table are overwritten with NUL bytes, so the file names none of them."""
    if data[:4] != b"\x7fELF" or data[4] != 2 or data[5] != 1:
        raise BinaryFormatError(f"{what}: not a 64-bit little-endian ELF file")
    out = bytearray(data)
    (phoff,) = struct.unpack_from("<Q", data, 32)
    phentsize, phnum = struct.unpack_from("<HH", data, 54)
    loads, dynamic = [], None
    for i in range(phnum):
        (p_type, _pf, p_offset, p_vaddr, _pa, p_filesz, _m, _a) = _unpack(
            "<IIQQQQQQ", data, phoff + i * phentsize, what)
        if p_type == 1:
            loads.append((p_vaddr, p_offset, p_filesz))
        elif p_type == 2:
            dynamic = (p_offset, p_filesz)
    if dynamic is None:
        return data
    off, size = dynamic
    entries = [_unpack("<qQ", data, off + 16 * k, what) for k in range(size // 16)]
    strtab = next((v for t, v in entries if t == 5), None)
    strtab = next((o + strtab - va for va, o, n in loads if strtab is not None
                   and va <= strtab < va + n), None)
    kept = []
    for tag, val in entries:
        if tag in (15, 29) and strtab is not None:
            start = strtab + val
            text = _cstring(data, start, what)
            stay = [p for p in text.split(":") if p and not p.startswith("/")]
            new = ":".join(stay).encode()
            out[start:start + len(text)] = new + b"\0" * (len(text) - len(new))
            if not stay:
                continue
        kept.append((tag, val))
        if tag == 0:
            break
    kept += [(0, 0)] * (len(entries) - len(kept))
    for k, (tag, val) in enumerate(kept):
        struct.pack_into("<qQ", out, off + 16 * k, tag, val)
    return bytes(out)


# ------------------------------------------------------------------------------------ PE

def _read_pe(path: Path, data: bytes) -> Linkage:
    what = str(path)
    (lfanew,) = _unpack("<I", data, 0x3C, what)
    if data[lfanew:lfanew + 4] != b"PE\0\0":
        raise BinaryFormatError(f"{what}: no PE signature")
    (machine, nsections, _ts, _sym, _nsym, opt_size, _chars) = _unpack(
        "<HHIIIHH", data, lfanew + 4, what)
    link = Linkage(path, "pe", PE_MACHINES.get(machine, f"unknown machine {machine:#x}"))
    opt = lfanew + 24
    (magic,) = _unpack("<H", data, opt, what)
    if magic != 0x20B:
        raise BinaryFormatError(f"{what}: not PE32+ (optional header magic {magic:#x})")
    (ndirs,) = _unpack("<I", data, opt + 108, what)
    dirs = [_unpack("<II", data, opt + 112 + 8 * i, what) for i in range(min(ndirs, 16))]
    sections = [_unpack("<8sIIII", data, opt + opt_size + 40 * i, what)
                for i in range(nsections)]

    def offset(rva: int) -> int:
        for _name, vsize, vaddr, raw_size, raw_ptr in sections:
            if vaddr <= rva < vaddr + max(vsize, raw_size):
                return raw_ptr + rva - vaddr
        raise BinaryFormatError(f"{what}: RVA {rva:#x} is in no section")

    def functions(thunk_rva: int) -> list[str]:
        names, k = [], offset(thunk_rva)
        while True:
            (entry,) = _unpack("<Q", data, k, what)
            if entry == 0:
                return names
            if entry >> 63:
                names.append(f"#{entry & 0xFFFF}")
            else:
                names.append(_cstring(data, offset(entry & 0x7FFFFFFF) + 2, what))
            k += 8

    def imports_of(rva: int, entry_size: int, name_at: int, thunk_at: tuple[int, int]) -> None:
        k = offset(rva)
        while True:
            entry = _unpack("<" + "I" * (entry_size // 4), data, k, what)
            if not any(entry):
                return
            dll = _cstring(data, offset(entry[name_at]), what)
            thunk = entry[thunk_at[0]] or entry[thunk_at[1]]
            link.needed.append(dll)
            link.imported_functions[dll] = functions(thunk) if thunk else []
            k += entry_size

    if len(dirs) > 1 and dirs[1][0]:  # IMAGE_DIRECTORY_ENTRY_IMPORT
        imports_of(dirs[1][0], 20, 3, (0, 4))  # OriginalFirstThunk, else FirstThunk
    if len(dirs) > 13 and dirs[13][0]:  # IMAGE_DIRECTORY_ENTRY_DELAY_IMPORT
        imports_of(dirs[13][0], 32, 1, (4, 4))  # ImportNameTableRVA

    if dirs and dirs[0][0]:  # IMAGE_DIRECTORY_ENTRY_EXPORT
        k = offset(dirs[0][0])
        (*_head, _nfunc, nnames, _funcs, names_rva, _ords) = _unpack("<IIHHIIIIIII", data, k,
                                                                    what)
        base = offset(names_rva) if nnames else 0
        link.exports = sorted(_cstring(data, offset(_unpack("<I", data, base + 4 * i, what)[0]),
                                       what) for i in range(nnames))
    return link
