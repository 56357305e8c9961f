"""Which files a report owns, so that writing one never deletes or overwrites a file it did not make.

A report ``<stem>.md`` writes files next to it whose names start with its stem (``<stem>.csv``,
``<stem>_tests.csv``, ``<stem>_<section>.md``, ...) and its figures into ``<stem>_files/``. That folder holds
the report's manifest (:data:`MANIFEST`): the names of the files next to ``<stem>.md`` and of the figures it
wrote. It is written before the first of them, marked open (a report killed half-way still owns what it
wrote: an open manifest owns every figure in the folder), and again at the end with what was written.

* :func:`check` (before anything is read or written): one line, :class:`ReportOutputError`, when ``--out``
  is not a ``.md`` path, when ``<stem>_files/`` exists without this report's manifest (a folder of the
  user's, or another report's) or holds a file its closed manifest does not list, or when a file the report
  writes next to it (``<stem>.md``, ``<stem>.csv``, ``<stem>_tests.csv``, ...; :data:`FIXED`) exists and is
  not in the manifest. A report made before manifests existed (its ``.md`` says ``by puma_bench.report``)
  is its own previous output.
* :func:`claim` (once the report knows its file names, before it writes): the same check, then the open
  manifest with the previous report's names and the new ones. Every file is then written to a temporary
  name and renamed (:func:`puma_bench.run.results.write_atomic`), so a report killed half-way leaves the
  previous one whole.
* :func:`finish` (after the last write): the previous report's files and figures that this one did not
  rewrite are removed (only names its manifest lists), and the manifest is rewritten with this report's names.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from puma_bench.core.schema import folder_kind
from puma_bench.core.settings import ConfigError
from puma_bench.run.results import TMP_SUFFIX, remove_stale_tmp, write_json

MANIFEST = "puma_bench_report.json"


class ReportOutputError(ConfigError):
    """The report's output would overwrite or delete a file it did not write; the message is one line."""


def files_dir(out: Path) -> Path:
    """The report's figure folder, ``<stem>_files/`` next to ``out``."""
    return out.parent / f"{out.stem}_files"


def _read(out: Path) -> dict:
    """The manifest of the report ``out`` (one made for another report name is not this one's: empty)."""
    try:
        data = json.loads((files_dir(out) / MANIFEST).read_text())
        if data.get("report") != out.name:
            raise ValueError("another report's manifest")
        names = {k: {n for n in data[k] if isinstance(n, str) and "/" not in n} for k in ("files", "figures")}
        return {**names, "open": bool(data.get("open", False))}
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return {"files": set(), "figures": set(), "open": False}


def _marked(out: Path) -> bool:
    """The figure folder holds this report's manifest (made for ``out.name``)."""
    try:
        return json.loads((files_dir(out) / MANIFEST).read_text()).get("report") == out.name
    except (OSError, ValueError, AttributeError):
        return False


def _legacy(out: Path) -> bool:
    """A report written before manifests existed: ``<stem>.md`` made by ``puma_bench.report`` (its own line)
    beside a figure folder without a manifest. Its files are the report's own, once."""
    try:
        head = out.read_text(errors="replace")[:2000]
    except OSError:
        return False
    return not (files_dir(out) / MANIFEST).exists() and "by `puma_bench.report`" in head


def owned(out: Path) -> set[str]:
    """The names next to ``out`` that the previous report there wrote (its manifest; empty without one)."""
    return _read(out)["files"]


def _foreign_figures(out: Path) -> list[Path]:
    """Files in ``<stem>_files/`` that no report wrote (not in a closed manifest; an open one owns them all)."""
    d, m = files_dir(out), _read(out)
    if not d.is_dir() or m["open"]:
        return []
    return sorted(p for p in d.iterdir() if p.name != MANIFEST and p.name not in m["figures"] and not _temporary(p))


def _temporary(p: Path) -> bool:
    """A writer's temporary file (:func:`puma_bench.run.results.tmp_path`): a report's own, or a killed one's."""
    return p.name.endswith(TMP_SUFFIX)


#: the names next to ``<stem>.md`` that every report may write, by suffix (the per-problem and appendix pages
#: are known once its runs are read: :func:`claim` checks them)
FIXED = (".md", ".csv", "_tests.csv", "_random_tests.csv", "_baselines.csv", "_commands.md", "_suite.md",
         "_validity.md")


def _existing(out: Path, names) -> list[Path]:
    """The files among ``names`` (next to ``out``) that exist."""
    return [out.parent / n for n in sorted(set(names)) if (out.parent / n).is_file() or (out.parent / n).is_symlink()]


def check(out: Path, names=None, sources=None) -> None:
    """ReportOutputError unless ``out`` may be written (see the module doc); nothing is written. ``names``: the
    files the report will write next to ``out`` (default: :data:`FIXED`, the ones every report writes);
    ``sources``: the folders the report reads (:func:`check_place`)."""
    out = Path(out)
    if out.suffix != ".md":
        raise ReportOutputError(f"--out {out}: the report is a markdown file, give a path ending in .md "
                                f"(e.g. {out.with_suffix('.md')})")
    d = files_dir(out)
    if d.exists() and not d.is_dir():
        raise ReportOutputError(f"--out {out}: {d} is a file, where the report keeps its figures; choose another "
                                "--out")
    check_place(out, sources)
    names = [out.stem + s for s in FIXED] if names is None else list(names)
    if _legacy(out):   # its previous report, from before manifests: all of it is the report's
        return
    marked = _marked(out)
    if d.is_dir() and not marked and any(p.name != MANIFEST and not _temporary(p) for p in d.iterdir()):
        raise ReportOutputError(f"--out {out}: {d} exists and is not this report's figure folder (it has no "
                                f"manifest {MANIFEST} for {out.name}); choose another --out, or move the folder")
    mine = owned(out)
    foreign = [p for p in _existing(out, names) if p.name not in mine] + (_foreign_figures(out) if marked else [])
    if foreign:
        shown = ", ".join(str(p) for p in foreign[:3]) + (", ..." if len(foreign) > 3 else "")
        raise ReportOutputError(f"--out {out}: {shown} exist(s) and was not written by a report there (not in "
                                f"{d / MANIFEST}); choose another --out, or move them")


def check_place(out: Path, sources=None) -> None:
    """ReportOutputError if ``out`` lies inside a run folder (its ``.hydra/`` or ``summary.json``), inside
    another report's figure folder, or in a sweep folder's job folders, at any depth: their files are another
    writer's. Directly in a sweep folder only when that sweep is one the report reads (``sources``; None:
    not known yet, the report checks again when it is)."""
    parent = Path(out).absolute().parent
    own = {Path(p).resolve() for p in sources} if sources is not None else None
    for folder in (parent, *parent.parents):
        kind = folder_kind(folder)
        if kind == "run":
            raise ReportOutputError(f"--out {out} is inside the run folder {folder}; write the report elsewhere")
        if (folder / MANIFEST).is_file():
            raise ReportOutputError(f"--out {out} is inside the figure folder of a report ({folder}); write the "
                                    "report elsewhere")
        if kind == "sweep" and folder != parent:
            raise ReportOutputError(f"--out {out} is inside the sweep folder {folder}; write the report elsewhere")
    if own is not None and (parent / "multirun.yaml").is_file() and parent.resolve() not in own:
        raise ReportOutputError(f"--out {out} is in the sweep folder {parent}, which this report does not read: its "
                                "report is its own; write this one elsewhere")


def _write(out: Path, names: set[str], figures: set[str], is_open: bool) -> None:
    d = files_dir(out)
    d.mkdir(parents=True, exist_ok=True)
    write_json({"report": out.name, "files": sorted(names), "figures": sorted(figures), "open": is_open},
               d / MANIFEST)


@dataclass(frozen=True)
class Claimed:
    """What the previous report there owned: its file names next to ``<stem>.md`` and its figures with their
    inode numbers (a figure the new report rewrites is renamed over the old one: a new inode)."""

    files: set[str]
    figures: dict[str, int]


def claim(out: Path, names: list[str]) -> Claimed:
    """Check ``out`` again with ``names`` (what this report writes next to it), then record the previous
    report's names and ``names`` in an open manifest. Nothing is removed yet: every file is written under a
    temporary name and renamed, so a report killed half-way leaves the previous one whole."""
    out = Path(out)
    check(out, names)
    d = files_dir(out)
    remove_stale_tmp(d)   # a killed report's temporaries (its writer is dead); nothing else
    remove_stale_tmp(out.parent)
    if _legacy(out):   # the previous report's own files, as far as this one knows them (it wrote PNGs only)
        m = {"files": {p.name for p in _existing(out, names)}, "figures": {p.name for p in d.glob("*.png")},
             "open": False}
    else:
        m = _read(out)
    figures = m["figures"] | ({p.name for p in d.iterdir() if p.name != MANIFEST and not _temporary(p)}
                              if m["open"] and d.is_dir() else set())
    _write(out, m["files"] | set(names), figures, True)
    inodes = {}
    for name in figures:
        try:
            inodes[name] = (d / name).stat().st_ino
        except OSError:
            pass
    return Claimed(m["files"], inodes)


def finish(out: Path, prev: Claimed, names: list[str]) -> None:
    """Remove the previous report's files that this one did not write (only names the manifest lists, and
    figures it did not rename over), then record this report's ``names``."""
    out = Path(out)
    for name in sorted(prev.files - set(names)):
        (out.parent / name).unlink(missing_ok=True)
    d = files_dir(out)
    for name, ino in prev.figures.items():
        try:
            if (d / name).stat().st_ino == ino:   # not rewritten by this report: the previous one's
                (d / name).unlink()
        except OSError:
            pass
    _write(out, set(names), {p.name for p in d.iterdir() if p.name != MANIFEST and p.is_file() and not _temporary(p)},
           False)
