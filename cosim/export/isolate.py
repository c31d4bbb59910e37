"""Each Python FMU's project code under a package name of its own build.

A Python host runs our Python-backed FMUs in its own interpreter, where one module name is one
module: two FMUs that both ship ``quadcosim.plant`` would run whichever copy was imported first,
and a ``quadcosim`` (or ``params``, ``controller``) of the host's would shadow theirs. So the
builder stages the project tree (``src/quadcosim/`` and the FMU's script module) and renames it
here before pythonfmu packs it:

* the package becomes ``quadcosim_<12 hex digits>``, the first 12 hex digits of the SHA-256 of
  the staged files (path and bytes of each, the script included) and the model identifier
  (:func:`unique_name`): another source, constant, parameter file or extension module, another
  name; the same sources, the same name (the same code);
* every Python file is rewritten with :mod:`tokenize` (:func:`rewrite_source`): each NAME token
  ``quadcosim`` and the head of each string token beginning ``quadcosim.`` (module paths held as
  data, e.g. ``"quadcosim.controller.params:RaibertParams"``); comments, other strings and the
  layout stay byte for byte;
* the script module moves inside the package (:func:`move_script`): ``resources/slavemodule.txt``
  names ``quadcosim_<hex>.<script>``, from which our FMU binary takes the package whose
  ``fmu_shell.host`` it imports. No top-level module name of ours is left in ``resources/``;
* the copy of pythonfmu that pythonfmu embeds (``resources/pythonfmu/``) moves inside the
  package as well, its imports rewritten (:func:`vendor_pythonfmu`), so that a host's own
  pythonfmu, of whatever version, is not the one the unit runs on.

Extension modules keep working: ``plant/c/_kernels`` has a name-independent ``PyInit__kernels``,
and ``controller/c/_qclaws`` is loaded by ctypes from its path.
"""

from __future__ import annotations

import hashlib
import inspect
import io
import re
import sys
import tokenize
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

#: the project's one top-level package, as the sources import it
PROJECT = "quadcosim"
#: hex digits of the SHA-256 in a build's package name
HASH_DIGITS = 12
#: a build's package name
UNIQUE_NAME = re.compile(rf"{PROJECT}_[0-9a-f]{{{HASH_DIGITS}}}")
#: the prefix and opening quote of a string token
_STRING_HEAD = re.compile(r"[A-Za-z]*(\"\"\"|'''|\"|')")
_FSTRING_START = getattr(tokenize, "FSTRING_START", None)  # Python 3.12+
_FSTRING_MIDDLE = getattr(tokenize, "FSTRING_MIDDLE", None)


class IsolationError(ValueError):
    """A staged file that cannot be renamed (it names the file and why)."""


def unique_name(files: dict[str, bytes], identifier: str) -> str:
    """``quadcosim_<hex>``: the first :data:`HASH_DIGITS` hex digits of the SHA-256 of
    ``files`` (path relative to the staged tree -> bytes, in path order, each path and length
    framed so that no two trees hash alike by concatenation) and the model identifier."""
    h = hashlib.sha256()
    for path in sorted(files):
        data = files[path]
        h.update(f"{path}\0{len(data)}\0".encode())
        h.update(data)
    h.update(f"model identifier\0{identifier}".encode())
    return f"{PROJECT}_{h.hexdigest()[:HASH_DIGITS]}"


def rewrite_source(text: str, new: str, where: str = "<source>") -> str:
    """``text`` (Python source) with the package :data:`PROJECT` renamed to ``new``: every
    NAME token ``quadcosim``, and ``quadcosim`` at the start of every string whose text begins
    ``quadcosim.``. Everything else is kept as it is.

    Raises
    ------
    IsolationError
        When ``text`` cannot be tokenized (naming ``where``, the line and the reason).
    """
    if not UNIQUE_NAME.fullmatch(new):
        raise IsolationError(f"{where}: {new!r} is no build package name (expected "
                             f"{PROJECT}_ and {HASH_DIGITS} hex digits)")
    lines = io.StringIO(text).readlines()
    starts = [0]
    for line in lines:
        starts.append(starts[-1] + len(line))
    edits: list[int] = []  # offsets in text where PROJECT begins and is to be renamed
    previous = None
    try:
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            at = starts[tok.start[0] - 1] + tok.start[1]
            if tok.type == tokenize.NAME and tok.string == PROJECT:
                edits.append(at)
            elif tok.type == tokenize.STRING:
                head = _STRING_HEAD.match(tok.string)
                if head and tok.string.startswith(PROJECT + ".", head.end()):
                    edits.append(at + head.end())
            elif (tok.type == _FSTRING_MIDDLE and previous == _FSTRING_START
                  and tok.string.startswith(PROJECT + ".")):
                edits.append(at)
            previous = tok.type
    except (tokenize.TokenError, SyntaxError) as exc:
        raise IsolationError(f"{where}: cannot be tokenized to rename the package "
                             f"{PROJECT!r} ({exc})") from None
    out, done = [], 0
    for at in edits:
        if text[at:at + len(PROJECT)] != PROJECT:  # the offsets are the tokenizer's: checked
            raise IsolationError(f"{where}: offset {at} holds {text[at:at + 20]!r}, expected "
                                 f"{PROJECT!r} (a line ending tokenize splits otherwise?)")
        out += [text[done:at], new]
        done = at + len(PROJECT)
    out.append(text[done:])
    return "".join(out)


def rewrite_file(path: Path, new: str) -> None:
    """Rewrite one Python file in place with :func:`rewrite_source` (its encoding kept)."""
    data = path.read_bytes()
    encoding, _ = tokenize.detect_encoding(io.BytesIO(data).readline)
    try:
        text = data.decode(encoding)
    except UnicodeDecodeError as exc:
        raise IsolationError(f"{path}: not {encoding} ({exc})") from None
    path.write_bytes(rewrite_source(text, new, str(path)).encode(encoding))


def isolate_tree(src: Path, script: Path, identifier: str) -> str:
    """Rename the staged tree in ``src`` (``src/quadcosim/`` and the script module
    ``script``, at ``src``'s top) to a name unique to its contents and ``identifier``:
    ``src/quadcosim`` becomes ``src/<name>``, every ``.py`` file in it and ``script`` are
    rewritten (:func:`rewrite_source`). Returns the name; the script stays where it is for
    pythonfmu (:func:`move_script` moves it into the package in the FMU)."""
    top = src / PROJECT
    files = {p.relative_to(src).as_posix(): p.read_bytes()
             for p in sorted(top.rglob("*")) if p.is_file()}
    files[script.relative_to(src).as_posix()] = script.read_bytes()
    name = unique_name(files, identifier)
    if (top / script.name).exists() or (top / script.stem).exists():
        raise IsolationError(f"{script}: the script module {script.stem!r} would clash with "
                             f"{top / script.name} in the package; rename the script")
    renamed = top.rename(src / name)
    for p in sorted(renamed.rglob("*.py")):
        rewrite_file(p, name)
    rewrite_file(script, name)
    return name


def move_script(items: dict[str, bytes], package: str, module: str) -> None:
    """In the FMU's members ``items`` (zip name -> bytes), move ``resources/<module>.py`` into
    ``resources/<package>/`` and make ``resources/slavemodule.txt`` name
    ``<package>.<module>``; then the copy of pythonfmu that pythonfmu puts in
    ``resources/pythonfmu/`` goes into the package too (:func:`vendor_pythonfmu`)."""
    old, new = f"resources/{module}.py", f"resources/{package}/{module}.py"
    if old not in items:
        raise IsolationError(f"the FMU has no {old} to move into {package}")
    if new in items:
        raise IsolationError(f"the FMU already holds {new}")
    items[new] = items.pop(old)
    items["resources/slavemodule.txt"] = f"{package}.{module}".encode()
    vendor_pythonfmu(items, package)


#: the FMU-side library pythonfmu embeds in every FMU it builds (``resources/pythonfmu/``)
PYTHONFMU = "pythonfmu"


def vendor_pythonfmu(items: dict[str, bytes], package: str) -> None:
    """Move ``resources/pythonfmu/`` to ``resources/<package>/pythonfmu/`` and point every
    import of it in the package's Python files there (:func:`rewrite_pythonfmu`), so that the
    unit runs on the pythonfmu it was built with, not on one a host has imported."""
    prefix = f"resources/{PYTHONFMU}/"
    for name in [n for n in items if n.startswith(prefix)]:
        target = f"resources/{package}/{PYTHONFMU}/{name[len(prefix):]}"
        if target in items:
            raise IsolationError(f"the FMU already holds {target}")
        items[target] = items.pop(name)
    for name in [n for n in items if n.startswith(f"resources/{package}/")
                 and n.endswith(".py")]:
        data = items[name]
        encoding, _ = tokenize.detect_encoding(io.BytesIO(data).readline)
        text = data.decode(encoding)
        rewritten = rewrite_pythonfmu(text, package, name)
        if rewritten != text:
            items[name] = rewritten.encode(encoding)


def rewrite_pythonfmu(text: str, package: str, where: str = "<source>") -> str:
    """``text`` with its imports of pythonfmu taken from ``<package>.pythonfmu``:
    ``from pythonfmu[.x] import ...`` becomes ``from <package>.pythonfmu[.x] import ...`` and
    ``import pythonfmu [as n]`` becomes ``from <package> import pythonfmu [as n]`` (the same
    binding). Other uses of the name (``pythonfmu.Fmi2Slave`` after the import) stay.

    Raises
    ------
    IsolationError
        For an import this cannot keep equivalent (``import pythonfmu.enums``, ``import os,
        pythonfmu``), naming ``where``, the line and what to write instead.
    """
    lines = io.StringIO(text).readlines()
    starts = [0]
    for line in lines:
        starts.append(starts[-1] + len(line))
    try:
        tokens = list(tokenize.generate_tokens(io.StringIO(text).readline))
    except (tokenize.TokenError, SyntaxError) as exc:
        raise IsolationError(f"{where}: cannot be tokenized to rename {PYTHONFMU!r} "
                             f"({exc})") from None
    edits: list[tuple[int, int, str]] = []  # (start, end, replacement) in text
    ignored = {tokenize.NL, tokenize.COMMENT, tokenize.INDENT, tokenize.DEDENT}
    code = [t for t in tokens if t.type not in ignored]

    def offset(pos: tuple[int, int]) -> int:
        return starts[pos[0] - 1] + pos[1]

    for i, tok in enumerate(code):
        if tok.type != tokenize.NAME or tok.string != PYTHONFMU or i == 0:
            continue
        before, after = code[i - 1], code[i + 1] if i + 1 < len(code) else None
        head = i - 1  # the statement's first token
        while head > 0 and code[head - 1].type not in (tokenize.NEWLINE, tokenize.ENCODING) \
                and code[head - 1].string not in (";", ":"):
            head -= 1
        first = code[head].string
        if before.string == "from" and first == "from":
            edits.append((offset(tok.start), offset(tok.end), f"{package}.{PYTHONFMU}"))
        elif (first == "import" and before is code[head] and after is not None
              and (after.type == tokenize.NEWLINE or after.string in (";", "as"))):
            edits.append((offset(before.start), offset(tok.end),
                          f"from {package} import {PYTHONFMU}"))
        elif first == "import" and before.string in ("import", ","):
            raise IsolationError(f"{where}:{tok.start[0]}: {lines[tok.start[0] - 1].strip()!r} "
                                 f"cannot be kept equivalent once {PYTHONFMU} lives in the "
                                 f"FMU's package; write `from {PYTHONFMU}[.module] import "
                                 "name` or `import pythonfmu` alone")
    out, done = [], 0
    for start, end, new in edits:
        out += [text[done:start], new]
        done = end
    out.append(text[done:])
    return "".join(out)


def model_class_name(script: Path) -> str:
    """The name of the FMU class in ``script`` as pythonfmu picks it (the non-abstract
    ``Fmi2Slave`` subclass with the longest ancestry; its name is the model identifier),
    imported from the project as it is installed."""
    import importlib.util

    from pythonfmu import Fmi2Slave

    spec = importlib.util.spec_from_file_location(f"_quadcosim_class_{script.stem}", script)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    found = {obj: len(inspect.getmro(obj)) for _, obj in inspect.getmembers(mod, inspect.isclass)
             if issubclass(obj, Fmi2Slave) and not inspect.isabstract(obj)}
    if not found:
        raise IsolationError(f"{script}: no class derived from pythonfmu's Fmi2Slave")
    longest = max(found.values())
    names = sorted(c.__name__ for c, n in found.items() if n == longest)
    if len(names) > 1:
        raise IsolationError(f"{script}: more than one FMU class ({', '.join(names)})")
    return names[0]


@contextmanager
def build_time_imports(src: Path, package: str, module: str) -> Iterator[None]:
    """pythonfmu imports the staged script from ``src`` (and leaves ``src`` on ``sys.path``).
    The modules this process already holds under the package's name (an FMU of the same
    sources, instantiated here, runs them) or the script's are set aside meanwhile, so that
    the build imports its staged files; afterwards the build process forgets ``src`` and what
    it imported from there (those files are gone) and gets its own modules back."""
    def ours(key: str) -> bool:
        return key in (package, module) or key.startswith(package + ".")

    kept = {k: sys.modules.pop(k) for k in [k for k in sys.modules if ours(k)]}
    try:
        yield
    finally:
        while str(src) in sys.path:
            sys.path.remove(str(src))
        for key in [k for k in sys.modules if ours(k)]:
            del sys.modules[key]
        sys.modules.update(kept)
