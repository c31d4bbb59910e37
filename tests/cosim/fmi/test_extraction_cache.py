"""The extraction cache (cosim/cache.py): FMUs unpacked once, keyed by hash, never beside the
FMU file; bounded in size without evicting an extraction another process holds."""

from __future__ import annotations

import os
import shutil
import stat
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from quadcosim.cosim.cache import (
    CACHE_ENV,
    CACHE_MB_ENV,
    COMPLETE,
    CacheError,
    extract,
    file_sha256,
    prune,
    size_bound,
)
from quadcosim.cosim.config.load import load_system
from quadcosim.cosim.fmi.fmu_file import open_extraction
from quadcosim.cosim.paths import ROOT
from quadcosim.cosim.run.runner import RunRequest, run


@pytest.fixture
def cache(tmp_path, monkeypatch) -> Path:
    root = tmp_path / "cache"
    monkeypatch.setenv(CACHE_ENV, str(root))
    return root


def listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_runs_leave_the_fmu_folders_alone(plant_fmu, cache, tmp_path):
    """A system whose FMUs sit in a writable folder and one in a read-only folder: after a
    run, both folders hold exactly what they held; the FMUs are in the cache, by hash."""
    writable, read_only = tmp_path / "library", tmp_path / "shared"
    writable.mkdir()
    read_only.mkdir()
    system = load_system("stand")
    shutil.copy(plant_fmu, writable / plant_fmu.name)
    ctrl = system.units["controller"].fmu
    shutil.copy(ctrl, read_only / ctrl.name)
    read_only.chmod(stat.S_IRUSR | stat.S_IXUSR | stat.S_IRGRP | stat.S_IXGRP)
    try:
        system.units["plant"].fmu = writable / plant_fmu.name
        system.units["controller"].fmu = read_only / ctrl.name
        before = listing(writable), listing(read_only)
        result = run(RunRequest(system, stop_time=0.05, plots=False, out_dir=tmp_path / "run"))
        assert result.status == "completed"
        assert (listing(writable), listing(read_only)) == before == ([plant_fmu.name],
                                                                      [ctrl.name])
    finally:
        read_only.chmod(stat.S_IRWXU)
    cached = sorted(p.name for p in cache.iterdir())
    assert cached == sorted([f"{plant_fmu.stem}-{file_sha256(plant_fmu)[:16]}",
                             f"{ctrl.stem}-{file_sha256(ctrl)[:16]}"])
    assert all((cache / name / COMPLETE).is_file() for name in cached)


def _archive(folder: Path, name: str, size: int) -> Path:
    path = folder / f"{name}.zip"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        z.writestr("payload.bin", os.urandom(size))
    return path


def _unzip(archive: Path):
    def unpack(folder: Path) -> None:
        with zipfile.ZipFile(archive) as z:
            z.extractall(folder)
    return unpack


def _hold_in_another_process(cache: Path, archive: Path) -> subprocess.Popen:
    code = ("import sys; from pathlib import Path; from cosim.cache import extract; "
            "from cosim.cache import file_sha256; import zipfile\n"
            f"a = Path({str(archive)!r})\n"
            "e = extract(a, file_sha256(a), '', lambda f: zipfile.ZipFile(a).extractall(f))\n"
            "print('held', flush=True); sys.stdin.read()\n")
    p = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdin=subprocess.PIPE,
                         stdout=subprocess.PIPE, text=True,
                         env={**os.environ, CACHE_ENV: str(cache)})
    assert p.stdout.readline().strip() == "held"
    return p


def test_the_cache_is_bounded_but_never_evicts_what_another_process_holds(cache, tmp_path,
                                                                       monkeypatch):
    monkeypatch.setenv(CACHE_MB_ENV, "0.25")  # room for one of the 200 kB archives
    archives = [_archive(tmp_path, f"a{k}", 200_000) for k in range(4)]
    holder = _hold_in_another_process(cache, archives[0])
    try:
        for a in archives[1:3]:
            with extract(a, file_sha256(a), "", _unzip(a)) as e:
                assert (e.path / "payload.bin").stat().st_size == 200_000
        names = sorted(p.name.split("-")[0] for p in cache.iterdir() if p.is_dir())
        # a0 is held by the other process and stays; a1 went when a2 came in
        assert names == ["a0", "a2"]
    finally:
        holder.stdin.close()
        holder.wait(timeout=30)
    a = archives[3]
    with extract(a, file_sha256(a), "", _unzip(a)):  # a0 is free now: evicted
        pass
    assert sorted(p.name.split("-")[0] for p in cache.iterdir() if p.is_dir()) == ["a3"]
    # held here: pruning to nothing keeps it
    with extract(a, file_sha256(a), "", _unzip(a)) as e:
        assert prune(cache, bound=0) == []
        assert e.path.is_dir()
    assert [p.name for p in prune(cache, bound=0)] == [e.path.name]


def test_an_extraction_is_reused_and_a_changed_fmu_gets_its_own(plant_fmu, cache, tmp_path):
    copy = tmp_path / plant_fmu.name
    shutil.copy(plant_fmu, copy)
    with open_extraction(copy) as first, open_extraction(plant_fmu) as second:
        assert first.path == second.path  # the same bytes: one folder
        assert first.path.parent == cache
    with zipfile.ZipFile(copy, "a") as z:
        z.writestr("documentation/extra.txt", "changed")
    with open_extraction(copy) as changed:
        assert changed.path != first.path and (changed.path / "documentation/extra.txt").exists()


def test_a_bad_size_bound_is_named(monkeypatch):
    monkeypatch.setenv(CACHE_MB_ENV, "lots")
    with pytest.raises(CacheError, match=r"\$QUADCOSIM_FMU_CACHE_MB = 'lots': expected a number"):
        size_bound()


def test_archive_digests_are_remembered_by_file_status(cache, tmp_path, monkeypatch):
    """A settled archive is hashed once; any change to it (same size, mtime set back) makes it
    hashed again; a fresh one is never remembered; an unwritable cache only costs the hash."""
    from quadcosim.cosim import cache as cache_mod

    fmu = tmp_path / "a.fmu"
    fmu.write_bytes(b"x" * 1000)
    old = fmu.stat().st_mtime_ns - 10**10
    os.utime(fmu, ns=(old, old))
    hashed = []
    real = cache_mod.file_sha256
    monkeypatch.setattr(cache_mod, "file_sha256", lambda p: hashed.append(p) or real(p))
    # the status-change time is now: not settled yet, not remembered
    assert cache_mod.archive_digest(fmu) == real(fmu) and len(hashed) == 1
    assert not (cache / cache_mod.DIGESTS).exists()
    monkeypatch.setattr(cache_mod, "SETTLE_SECONDS", 0.0)
    assert cache_mod.archive_digest(fmu) == real(fmu) and len(hashed) == 2
    assert len(list((cache / cache_mod.DIGESTS).iterdir())) == 1
    assert cache_mod.archive_digest(fmu) == real(fmu) and len(hashed) == 2  # remembered
    # the same size, the modification time set back: the change time moved, hashed again
    fmu.write_bytes(b"y" * 1000)
    os.utime(fmu, ns=(old, old))
    assert cache_mod.archive_digest(fmu) == real(fmu) != file_sha256_of(b"x" * 1000)
    assert len(hashed) == 3
    # a cache folder that cannot be written: the digest all the same
    monkeypatch.setenv(CACHE_ENV, str(fmu))  # a file where the folder would be
    assert cache_mod.archive_digest(tmp_path / "a.fmu") == real(fmu)


def file_sha256_of(data: bytes) -> str:
    import hashlib

    return hashlib.sha256(data).hexdigest()
