"""The extraction cache: FMUs and SSP archives unpacked once, never beside the user's files.

An archive is unpacked into ``<cache>/<stem>-<kind><sha16>/`` (its SHA-256 names it, so a
changed file gets a new folder). The cache is ``$QUADCOSIM_FMU_CACHE`` or the platform's cache
folder (``$XDG_CACHE_HOME/quadcosim/fmu`` or ``~/.cache/quadcosim/fmu`` on Linux,
``~/Library/Caches/quadcosim/fmu`` on macOS, ``%LOCALAPPDATA%\\quadcosim\\cache\\fmu`` on
Windows); nothing is ever written into the folder that holds the archive, so a shared FMU library
or a folder under version control stays as it is.

Concurrency: an extraction is unpacked into a temporary sibling and renamed into place, marked
complete by its ``.complete`` file, so no process ever sees half an FMU. A process that uses an
extraction holds a shared lock on that file (:class:`Extraction`, from :func:`extract` until
:meth:`Extraction.release`: a :class:`cosim.fmi.unit.Unit` holds it from instantiation until the
instance is freed; a sweep worker likewise).

Digests: the SHA-256 of an archive names its extraction and goes into a run's summary; hashing
the 23 MB plant FMU costs about 18 ms of every run, so :func:`archive_digest` remembers it in
``<cache>/.digests/`` by the archive's resolved path and its file status (size, modification
and status-change times in ns, inode, device). Any write to the file changes its status-change
time, which no user can set, and an archive changed less than :data:`SETTLE_SECONDS` ago is
hashed every time and not remembered (a second write within the file system's timestamp
granularity could otherwise leave the status unchanged).

Size: after each new extraction the least recently used extractions are removed until the cache
holds at most ``$QUADCOSIM_FMU_CACHE_MB`` megabytes (default :data:`DEFAULT_CACHE_MB`); one
whose lock another process holds is never removed (it is skipped, and the cache may then stay
above the bound until it is released). Where file locks are not available (Windows) nothing is
removed.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no eviction
    fcntl = None

#: environment variable: the cache folder
CACHE_ENV = "QUADCOSIM_FMU_CACHE"
#: environment variable: the cache's size bound (MB)
CACHE_MB_ENV = "QUADCOSIM_FMU_CACHE_MB"
DEFAULT_CACHE_MB = 4096
#: marks a complete extraction (holds its SHA-256 and size in bytes); the lock file too
COMPLETE = ".complete"
#: touched at every use: the order of eviction
USED = ".used"
#: the folder of remembered archive digests (never evicted: it holds no COMPLETE file)
DIGESTS = ".digests"
#: an archive whose status changed less than this long ago is not remembered (s)
SETTLE_SECONDS = 2.0


class CacheError(OSError):
    """The cache folder cannot be used."""


def cache_root() -> Path:
    """The cache folder (see the module docstring)."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    if sys.platform == "win32":  # pragma: no cover - not tested here
        base = Path(os.environ.get("LOCALAPPDATA", Path.home() / "AppData" / "Local"))
        return base / "quadcosim" / "cache" / "fmu"
    if sys.platform == "darwin":  # pragma: no cover - not tested here
        return Path.home() / "Library" / "Caches" / "quadcosim" / "fmu"
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "quadcosim" / "fmu"


def size_bound() -> int:
    """The cache's size bound in bytes (``$QUADCOSIM_FMU_CACHE_MB``)."""
    raw = os.environ.get(CACHE_MB_ENV)
    if raw is None:
        return DEFAULT_CACHE_MB << 20
    try:
        mb = float(raw)
    except ValueError:
        raise CacheError(f"${CACHE_MB_ENV} = {raw!r}: expected a number of megabytes") \
            from None
    if not mb >= 0:
        raise CacheError(f"${CACHE_MB_ENV} = {raw!r}: expected a number of megabytes >= 0")
    return int(mb * (1 << 20))


def file_sha256(path: Path) -> str:
    """Hex SHA-256 of a file."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def _status_key(st: os.stat_result) -> str:
    return f"{st.st_size} {st.st_mtime_ns} {st.st_ctime_ns} {st.st_ino} {st.st_dev}"


def archive_digest(archive: Path, root: Path | None = None) -> str:
    """The hex SHA-256 of ``archive``, remembered by its path and file status (see the module
    docstring); a cache folder that cannot be written only means hashing every time."""
    archive = Path(archive).resolve()
    st = archive.stat()
    key = _status_key(st)
    root = Path(root) if root is not None else cache_root()
    memo = root / DIGESTS / hashlib.sha256(str(archive).encode()).hexdigest()[:32]
    try:
        saved = memo.read_text(encoding="utf-8").split("\n")
        if len(saved) >= 3 and saved[0] == str(archive) and saved[1] == key \
                and len(saved[2]) == 64:
            return saved[2]
    except (OSError, UnicodeDecodeError):
        pass
    digest = file_sha256(archive)
    settled = time.time_ns() - st.st_ctime_ns > SETTLE_SECONDS * 1e9
    if settled and _status_key(archive.stat()) == key:  # unchanged while it was read
        try:
            memo.parent.mkdir(parents=True, exist_ok=True)
            tmp = memo.with_name(f".{memo.name}-{os.getpid()}-{time.monotonic_ns()}")
            tmp.write_text(f"{archive}\n{key}\n{digest}\n", encoding="utf-8")
            os.replace(tmp, memo)
        except OSError:
            pass
    return digest


class Extraction:
    """An unpacked archive in use: ``path``; the shared lock is held until :meth:`release`."""

    def __init__(self, path: Path, fd: int | None) -> None:
        self.path = path
        self._fd = fd

    @property
    def held(self) -> bool:
        return self._fd is not None

    def release(self) -> None:
        """Let the cache evict this extraction again (idempotent)."""
        if self._fd is not None:
            os.close(self._fd)  # closing drops the lock
            self._fd = None

    def __enter__(self) -> Extraction:
        return self

    def __exit__(self, *exc) -> None:
        self.release()

    def __del__(self) -> None:
        self.release()


def extract(archive: Path, sha256: str, kind: str, unpack: Callable[[Path], None],
            root: Path | None = None) -> Extraction:
    """The extraction of ``archive`` (unpacked by ``unpack(folder)`` if not cached yet), held.

    ``kind`` tells archives of one stem apart (``""`` for FMUs, ``"ssp-"`` for SSPs).
    """
    archive = Path(archive)
    root = Path(root) if root is not None else cache_root()
    target = root / f"{archive.stem}-{kind}{sha256[:16]}"
    for _ in range(3):  # an extraction evicted between finding and locking it is made again
        held = _hold(target)
        if held is not None:
            return held
        _unpack_into(target, sha256, unpack)
        held = _hold(target)
        if held is not None:
            prune(root, keep=target)
            return held
    raise CacheError(f"cannot keep an extraction of {archive} in {root}: it was removed "
                     "three times while being opened (is another process clearing the cache?)")


def _hold(target: Path) -> Extraction | None:
    """Lock ``target``'s completion mark (shared) if it is complete; None if it is not."""
    mark = target / COMPLETE
    try:
        fd = os.open(mark, os.O_RDONLY)
    except FileNotFoundError:
        return None
    if fcntl is not None:
        fcntl.flock(fd, fcntl.LOCK_SH)
        try:  # evicted meanwhile: the mark we locked is no longer at that path
            same = os.stat(mark).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            same = False
        if not same:
            os.close(fd)
            return None
    try:
        (target / USED).touch()
    except OSError:
        pass  # a read-only cache still serves
    return Extraction(target, fd)


def _unpack_into(target: Path, sha256: str, unpack: Callable[[Path], None]) -> None:
    root = target.parent
    try:
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}-", dir=root))
    except OSError as exc:
        raise CacheError(f"cannot create the FMU cache {root}: {exc} (set ${CACHE_ENV} to a "
                         "writable folder)") from None
    try:
        unpack(tmp)
        size = sum(f.stat().st_size for f in tmp.rglob("*") if f.is_file())
        (tmp / COMPLETE).write_text(f"{sha256}\n{size}\n")
        if (target / COMPLETE).exists():  # another process finished meanwhile: use it
            return
        if target.exists():  # a stale incomplete extraction
            shutil.rmtree(target, ignore_errors=True)
        try:
            tmp.rename(target)
        except OSError:  # another process was faster
            if not (target / COMPLETE).exists():
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _size(folder: Path) -> int:
    try:
        return int((folder / COMPLETE).read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return 0


def _last_used(folder: Path) -> float:
    for name in (USED, COMPLETE):
        try:
            return (folder / name).stat().st_mtime
        except OSError:
            continue
    return 0.0


def prune(root: Path | None = None, keep: Path | None = None,
          bound: int | None = None) -> list[Path]:
    """Remove least recently used extractions until the cache holds at most ``bound`` bytes
    (default :func:`size_bound`); never ``keep`` nor one whose lock another process holds.
    Returns the folders removed."""
    root = Path(root) if root is not None else cache_root()
    bound = size_bound() if bound is None else bound
    if fcntl is None or not root.is_dir():
        return []
    folders = [p for p in root.iterdir() if p.is_dir() and (p / COMPLETE).exists()]
    total = sum(_size(p) for p in folders)
    removed = []
    for folder in sorted(folders, key=_last_used):
        if total <= bound:
            break
        if keep is not None and folder == keep:
            continue
        size = _evict(folder)
        if size is not None:
            total -= size
            removed.append(folder)
    return removed


def _evict(folder: Path) -> int | None:
    """Remove ``folder`` if no process holds it; its size in bytes if removed, else None."""
    try:
        fd = os.open(folder / COMPLETE, os.O_RDONLY)
    except FileNotFoundError:
        return None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return None  # in use
        size = _size(folder)
        gone = folder.with_name(f".evicting-{folder.name}-{os.getpid()}-{time.monotonic_ns()}")
        try:
            folder.rename(gone)  # atomic: a new user no longer finds it
        except OSError:
            return None
    finally:
        os.close(fd)
    shutil.rmtree(gone, ignore_errors=True)
    return size
