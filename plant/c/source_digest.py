"""The digest of the kernels' C sources, which the extension module carries from its build.

``setup.py`` loads this file by path (it cannot import the package before the extension is
built) and compiles the digest into ``plant.c._kernels`` as ``SOURCE_DIGEST``;
:mod:`plant.c` compares it with the sources beside the module, so that a module built from
other sources is refused instead of silently used. Plain Python, no imports of the project.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

#: the files the extension module is built from (names in this folder)
SOURCE_PATTERNS = ("*.c", "*.h")


def source_files(folder: Path) -> list[Path]:
    """The C sources and headers in ``folder``, sorted by name."""
    return sorted({p for pattern in SOURCE_PATTERNS for p in Path(folder).glob(pattern)},
                  key=lambda p: p.name)


def source_digest(folder: Path) -> str | None:
    """sha256 over the names and bytes of :func:`source_files`; None if there are none."""
    files = source_files(folder)
    if not files:
        return None
    h = hashlib.sha256()
    for p in files:
        h.update(p.name.encode() + b"\0")
        h.update(p.read_bytes())
        h.update(b"\0")
    return h.hexdigest()
