"""Where a result came from: the git commit of the code and the versions of the packages.

One function each, shared by the run (``summary.json``) and the report's reproducibility footer.
"""

from __future__ import annotations

import functools
import platform
import subprocess
from importlib import metadata
from pathlib import Path

#: the packages whose versions a run records
RUN_PACKAGES = ("puma-bench", "numpy", "pin", "pymoo", "deap", "numba", "hydra-core", "rerun-sdk", "pandas", "scipy")


def package_versions(packages=RUN_PACKAGES) -> dict[str, str]:
    """{"python": version, package: version} for the installed ones of ``packages``."""
    return dict(_versions(tuple(packages)))


@functools.lru_cache(maxsize=8)
def _versions(packages: tuple[str, ...]) -> tuple[tuple[str, str], ...]:
    # once per process: the code a process runs is the code it imported (metadata scans site-packages,
    # ~0.1 s per call, paid by every job of a sweep otherwise)
    out = {"python": platform.python_version()}
    for name in packages:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            pass
    return tuple(out.items())


#: what "the code" is, for mark_dirty: the package, its configs, the Hydra plugin, the packaging
#: (not reports/ or the READMEs: regenerating a committed report must not mark its own code dirty)
CODE_PATHS = ("puma_bench", "conf", "hydra_plugins", "pyproject.toml")


@functools.lru_cache(maxsize=1)
def code_commit() -> str | None:
    """:func:`git_commit` of this package, once per process, as the code a process runs is the code it imported
    (a ``git`` subprocess per run cost 5-10 ms, paid by every run of a sweep otherwise)."""
    return git_commit()


def git_commit(where: Path | None = None, *, mark_dirty: bool = False) -> str | None:
    """HEAD of the checkout holding ``where`` (default: this package), None outside a git checkout or
    without git; ``mark_dirty`` appends " (with uncommitted changes)" when tracked files of the code
    (:data:`CODE_PATHS`) differ from HEAD."""
    cwd = Path(where) if where is not None else Path(__file__).resolve().parent
    try:
        res = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10, cwd=cwd)
        head = res.stdout.strip() if res.returncode == 0 else ""
        if not head:
            return None
        if mark_dirty:
            dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--",
                                    *(f":(top){p}" for p in CODE_PATHS)],
                                   capture_output=True, text=True, timeout=10, cwd=cwd).stdout.strip()
            head += " (with uncommitted changes)" if dirty else ""
        return head
    except (OSError, subprocess.SubprocessError):
        return None
