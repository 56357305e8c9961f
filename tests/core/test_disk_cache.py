"""Arrays kept on disk (puma_bench.core.disk_cache): the same bits as computed, computed once, never trusted
when the file was altered, another file when the key or the source changes, and only a slower start when the
folder cannot be written. The real user: the stable gain space's base region."""

from __future__ import annotations

import os

import numpy as np
import pytest

from puma_bench.core import disk_cache
from puma_bench.model import stable_gains
from puma_bench.model.scenario import load_scenario


@pytest.fixture
def root(tmp_path, monkeypatch):
    monkeypatch.setenv("PUMA_BENCH_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _counting(values):
    calls = []

    def compute():
        calls.append(1)
        return {"x": np.asarray(values, dtype=float), "n": np.arange(3)}

    return compute, calls


def test_computed_once_then_read_back_bit_for_bit(root, tmp_path):
    src = tmp_path / "src.py"
    src.write_text("x = 1\n")
    compute, calls = _counting([0.1, 0.2, np.pi])
    a = disk_cache.cached_arrays("kind", {"k": 1}, [src], compute)
    b = disk_cache.cached_arrays("kind", {"k": 1}, [src], compute)
    assert len(calls) == 1 and len(list((root / "kind").glob("*.npz"))) == 1
    assert all(np.array_equal(a[k], b[k]) and a[k].dtype == b[k].dtype for k in a)
    assert b["x"].tobytes() == np.array([0.1, 0.2, np.pi]).tobytes()
    disk_cache.cached_arrays("kind", {"k": 2}, [src], compute)            # another key: another file
    src.write_text("x = 2\n")
    disk_cache.cached_arrays("kind", {"k": 1}, [src], compute)            # the code changed: another file
    assert len(calls) == 3 and len(list((root / "kind").glob("*.npz"))) == 3
    assert not list((root / "kind").glob(".*tmp*"))                       # no temporary file left


@pytest.mark.parametrize("damage", ["truncate", "flip", "resave"])
def test_an_altered_file_is_computed_again(root, tmp_path, damage):
    src = tmp_path / "src.py"
    src.write_text("x = 1\n")
    compute, calls = _counting([1.0, 2.0])
    disk_cache.cached_arrays("kind", {}, [src], compute)
    (path,) = (root / "kind").glob("*.npz")
    raw = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(raw[: len(raw) // 2])
    elif damage == "flip":
        with np.load(path) as z:                               # same file layout, one value changed
            arrays = {k: z[k] for k in z.files}
        arrays["x"] = arrays["x"] + np.array([0.0, 2.0 ** -51])      # the last bits of one value
        np.savez(path, **arrays)
    else:                                                       # a plausible file without the checksum
        np.savez(path, x=np.array([9.0, 9.0]), n=np.arange(3))
    out = disk_cache.cached_arrays("kind", {}, [src], compute)
    assert len(calls) == 2 and np.array_equal(out["x"], [1.0, 2.0])
    again = disk_cache.cached_arrays("kind", {}, [src], compute)  # the file was replaced by a good one
    assert len(calls) == 2 and np.array_equal(again["x"], [1.0, 2.0])


def test_a_folder_keeps_the_files_used_last_and_never_touches_another(root, tmp_path, monkeypatch):
    monkeypatch.setattr(disk_cache, "KEEP", 3)
    src = tmp_path / "src.py"
    src.write_text("x = 1\n")
    (root / "kind").mkdir(parents=True)
    mine = {"notes.txt": b"mine", f"{'a' * 64}.txt": b"mine too", f"{'g' * 64}.npz": b"not a hex name"}
    for name, data in mine.items():
        (root / "kind" / name).write_bytes(data)
    compute, calls = _counting([1.0])
    for k in range(3):
        disk_cache.cached_arrays("kind", {"k": k}, [src], compute)
    first = disk_cache.digest({"k": 0}, [src]) + ".npz"
    os.utime(root / "kind" / first, ns=(1, 1))                  # written long ago ...
    disk_cache.cached_arrays("kind", {"k": 0}, [src], compute)    # ... and used now: kept
    assert len(calls) == 3
    disk_cache.cached_arrays("kind", {"k": 3}, [src], compute)    # a fourth: the one used longest ago goes
    kept = {p.name for p in (root / "kind").glob("*.npz")} - set(mine)
    assert kept == {disk_cache.digest({"k": k}, [src]) + ".npz" for k in (0, 2, 3)}
    assert {name: (root / "kind" / name).read_bytes() for name in mine} == mine


def test_a_folder_that_cannot_be_written_only_computes(tmp_path, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder\n")
    monkeypatch.setenv("PUMA_BENCH_CACHE_DIR", str(blocker / "cache"))   # below a file: mkdir fails, even as root
    src = tmp_path / "src.py"
    src.write_text("x = 1\n")
    compute, calls = _counting([3.0])
    for _ in range(2):
        assert np.array_equal(disk_cache.cached_arrays("kind", {}, [src], compute)["x"], [3.0])
    assert len(calls) == 2 and blocker.read_text() == "not a folder\n"


def test_base_region_from_disk_is_the_computed_one(root):
    margins = load_scenario("realistic").space.margins
    stable_gains.base_region.cache_clear()
    first = stable_gains.base_region(margins)                  # computed and written
    stable_gains.base_region.cache_clear()
    second = stable_gains.base_region(margins)                 # read from disk
    direct = stable_gains._compute_base_region(margins)
    assert len(list((root / "base_region").glob("*.npz"))) == 1
    for name in ("kd", "lo", "hi"):
        assert getattr(first, name).tobytes() == getattr(direct, name).tobytes() == getattr(second, name).tobytes()
