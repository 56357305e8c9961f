"""A report never deletes or overwrites a file it did not write (report.manifest): the real command on
synthetic runs, a user's files next to ``--out`` and in its figure folder, checked byte for byte."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from puma_bench.report.manifest import MANIFEST
from puma_bench.report.synthetic import write_run

REF = [1.2, 1.2]


def _sweep(root: Path) -> Path:
    for ops, e in (("realvalued", 0.0), ("sbx_pm", 0.05)):
        for s in range(3):
            F = np.array([[0.0, 1.0 + e + 0.01 * s], [1.0 + e + 0.01 * s, 0.0]])
            write_run(root / f"{ops}_{s}", archive_F=F, population_F=F, found_at=[1, 2], pop_size=4, n_gen=4,
                      seed=s, operators=ops, scenario="synthetic",
                      summary_extra={"hv_reference": REF, "hv_reference_source": "a test's reference controller"})
    return root


def report(sweep: Path, out: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "puma_bench.report", str(sweep), "--out", str(out), "--no-simulate"],
                          capture_output=True, text=True, timeout=600)


def digest(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_users_files_are_never_touched_and_the_reports_own_are_replaced(tmp_path):
    sweep = _sweep(tmp_path / "sweep")
    notes = tmp_path / "notes"
    (notes / "thesis_files").mkdir(parents=True)
    (notes / "thesis_files" / "mine.png").write_bytes(b"my figure")
    (notes / "thesis.csv").write_text("my,data\n1,2\n")
    (notes / "data.csv").write_text("x\n1\n")
    before = digest(notes)
    for out, says in ((notes / "thesis.md", "thesis_files exists and is not this report's figure folder"),
                      (notes / "data.csv", "give a path ending in .md")):
        res = report(sweep, out)
        lines = res.stderr.strip().splitlines()
        assert res.returncode == 2 and len(lines) == 1 and says in lines[0], res.stderr
        assert digest(notes) == before                      # nothing written, nothing lost
    (notes / "thesis_files" / "mine.png").unlink()          # only the csv is the user's now
    (notes / "thesis_files").rmdir()
    res = report(sweep, notes / "thesis.md")
    assert res.returncode == 2 and "thesis.csv exist(s) and was not written by a report there" in res.stderr
    assert (notes / "thesis.csv").read_text() == "my,data\n1,2\n"

    # a fresh place: written with its manifest; written again in place (its own files); a user's file
    # beside it or in its figure folder stops the next one, untouched
    out = tmp_path / "rep" / "r.md"
    res = report(sweep, out)
    assert res.returncode == 0, res.stderr
    m = json.loads((tmp_path / "rep" / "r_files" / MANIFEST).read_text())
    assert m["open"] is False and {"r.md", "r.csv", "r_tests.csv", "r_commands.md"} <= set(m["files"])
    assert set(m["figures"]) == {p.name for p in (tmp_path / "rep" / "r_files").glob("*.png")} != set()
    assert set(m["files"]) == {p.name for p in (tmp_path / "rep").iterdir() if p.is_file()}
    # a report made before manifests (its .md says so, no manifest): its own previous output, replaced
    (tmp_path / "rep" / "r_files" / MANIFEST).unlink()
    assert report(sweep, out).returncode == 0 and (tmp_path / "rep" / "r_files" / MANIFEST).is_file()
    assert report(sweep, out).returncode == 0
    (tmp_path / "rep" / "r_suite.md").write_text("mine")     # a name a report writes, not this one's yet
    (tmp_path / "rep" / "r_files" / "mine.png").write_bytes(b"mine")
    (tmp_path / "rep" / "r_notes.md").write_text("mine")     # a name no report writes: never in the way
    before = digest(tmp_path / "rep")
    res = report(sweep, out)
    assert res.returncode == 2 and "r_suite.md" in res.stderr and "mine.png" in res.stderr, res.stderr
    assert "r_notes.md" not in res.stderr and digest(tmp_path / "rep") == before
    # another report beside it whose name starts with this one's: no obstacle, and not touched
    other = report(sweep, tmp_path / "rep" / "r_seed.md")
    assert other.returncode == 0, other.stderr
    # a report killed half-way leaves an open manifest: the next one owns and replaces what it wrote
    (tmp_path / "rep" / "r_suite.md").unlink()
    (tmp_path / "rep" / "r_files" / "mine.png").unlink()
    m["open"] = True
    (tmp_path / "rep" / "r_files" / MANIFEST).write_text(json.dumps(m))
    (tmp_path / "rep" / "r_files" / "half_written.png").write_bytes(b"")
    seed_files = digest(tmp_path / "rep" / "r_seed_files")
    assert report(sweep, out).returncode == 0
    assert not (tmp_path / "rep" / "r_files" / "half_written.png").exists()
    assert (tmp_path / "rep" / "r_notes.md").read_text() == "mine" and (tmp_path / "rep" / "r_seed.md").is_file()
    assert digest(tmp_path / "rep" / "r_seed_files") == seed_files
    # another report's manifest copied beside it is not this report's: its folder is refused, nothing deleted
    import shutil
    shutil.copytree(tmp_path / "rep" / "r_files", tmp_path / "rep" / "v2_files")
    before = digest(tmp_path / "rep")
    res = report(sweep, tmp_path / "rep" / "v2.md")
    assert res.returncode == 2 and "v2_files exists and is not this report's figure folder" in res.stderr
    assert digest(tmp_path / "rep") == before


def test_a_report_never_lands_in_another_writers_folder(tmp_path):
    """--out inside a run folder (or its .hydra/), in another sweep's folder, or in a report's figure folder:
    one line, exit 2, nothing written there."""
    sweep = _sweep(tmp_path / "s")
    other = tmp_path / "other"
    other.mkdir()
    (other / "multirun.yaml").write_text("")
    run = sweep / "realvalued_0"
    first = report(sweep, tmp_path / "out" / "r.md")
    assert first.returncode == 0, first.stderr[-2000:]
    before = digest(tmp_path)
    for out, says in ((run / "r.md", f"is inside the run folder {run}"),
                      (run / ".hydra" / "r.md", f"is inside the run folder {run}"),
                      (other / "report.md", f"is in the sweep folder {other}, which this report does not read"),
                      (tmp_path / "out" / "r_files" / "x.md", "is inside the figure folder of a report")):
        proc = report(sweep, out)
        assert proc.returncode == 2 and says in proc.stderr and len(proc.stderr.strip().splitlines()) == 1, \
            proc.stderr[-2000:]
    assert digest(tmp_path) == before


def test_a_killed_reports_temporaries_never_block_the_next(tmp_path):
    """A report killed while writing leaves `.<name>.<pid>.<token>.puma_bench.tmp` files (its manifest's, a
    figure's): the next report removes those of dead writers and completes."""
    sweep = _sweep(tmp_path / "s")
    out = tmp_path / "out" / "r.md"
    assert report(sweep, out).returncode == 0
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()
    stale = [out.parent / "r_files" / f".{MANIFEST}.{dead}.abcdef123456.puma_bench.tmp",
             out.parent / "r_files" / f".fronts.png.{dead}.abcdef123456.puma_bench.tmp",
             out.parent / f".r.md.{dead}.abcdef123456.puma_bench.tmp"]
    for p in stale:
        p.write_text("half")
    again = report(sweep, out)
    assert again.returncode == 0, again.stderr[-2000:]
    assert not any(p.exists() for p in stale)
