"""Hydra callback: after a multirun, the sweep's merged recording, its comparison report and the table
of its jobs."""

from __future__ import annotations

import concurrent.futures
import contextlib
import hashlib
import sys
import time
from pathlib import Path
from typing import Any

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

from puma_bench.core.paths import conf_dir
from puma_bench.core.settings import REPORT, ConfigError, check
from puma_bench.tracking import merge  # noqa: F401
from puma_bench.tracking.merge import merge_sweep

from .console import say, shown, slow_step

#: the sweep the launching process is running, until its table is printed: (sweep folder, start time)
_pending: tuple[Path, float] | None = None
#: record of what the merged recording and the report were made from (written by us, in the sweep folder)
STAMP = ".sweep_outputs.json"
#: why the finished sweep's outputs are missing (one line each, said after its table): the app exits 1 then
missing_outputs: list[str] = []
#: the error that ended ``on_multirun_end`` early (Hydra turns it into a warning): the pending table says it
_end_error: BaseException | None = None
# swept keys that are not factors the report compares: the seeds are its replicates, robot and scenario its
# sections (one problem each)
_NOT_FACTORS = {"seed", "robot", "scenario"}


def report_question(compare, baseline) -> dict:
    """The sweep report's question (``hydra.callbacks.sweep_outputs``' parameters, conf/config.yaml)
    checked: ``{"compare": [...], "baseline": {...}}`` (settings.REPORT)."""
    plain = {k: OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v
             for k, v in (("compare", compare), ("baseline", baseline))}
    return check(plain, REPORT, "hydra.callbacks.sweep_outputs")


class SweepOutputs(Callback):
    """``on_multirun_end`` (parent process, after every job succeeded): ``sweep.rrd`` and ``report.md``
    in the sweep folder, then the jobs' table. Hydra skips it when a job fails; the app then prints the
    table alone (:func:`print_pending_table`); run ``python -m puma_bench.report <sweep>`` and
    ``python -m puma_bench.tracking.merge <sweep>`` by hand after fixing the job, or resume.
    ``compare`` and ``baseline``: the question the report answers (:func:`report_question`).

    Both are skipped when the sweep's run files are those they were made from (a resumed finished sweep):
    :func:`puma_bench.app.runs.index_digest` of the run folders, kept in ``<sweep>/.sweep_outputs.json``."""

    def __init__(self, *, compare, baseline) -> None:
        self.question = report_question(compare, baseline)

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        global _pending
        _pending = (Path(config.hydra.sweep.dir), time.time())

    @staticmethod
    def _start(sweep: Path, merge_now: bool, report_now: bool, stack: contextlib.ExitStack) -> Any:
        """What runs beside the report: its figure workers, then the merge in a thread (mostly rerun's CLI
        and file hashing, beside the report's Python). The workers are forked first, while this process
        has no other thread (:func:`puma_bench.report.figures.drawing`); ``build_report`` uses them.
        Only when the report is already imported (the app's launcher does that while the jobs run):
        otherwise its import (about 4 s) overlaps the merge instead, and the figures are drawn here.
        Returns the merge's future, or None."""
        if report_now and "puma_bench.report.markdown" in sys.modules:
            from puma_bench.report import figures

            stack.enter_context(figures.drawing(figures.figure_workers()))
        if not merge_now:
            return None
        # the merge module is imported at this module's top, not in the thread: two threads importing at once
        pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="merge")
        stack.callback(pool.shutdown, wait=False)
        return pool.submit(_merge, sweep)

    def on_multirun_end(self, config: DictConfig, **kwargs: Any) -> None:
        global _end_error
        try:
            self._end(config)
        except BaseException as err:   # Hydra would only warn and exit 0: the pending table says it instead
            _end_error = err
            raise

    def _end(self, config: DictConfig) -> None:
        from puma_bench.run import results

        from .runs import index_digest

        global _pending
        sweep = Path(config.hydra.sweep.dir)
        started = _pending[1] if _pending else None
        digest = index_digest([sweep])
        try:
            stamp = results.read_json(sweep / STAMP)
        except (OSError, ValueError):
            stamp = {}
        stamp = stamp if isinstance(stamp, dict) else {}
        lines = []
        merged, report = sweep / "sweep.rrd", sweep / "report.md"
        merge_now = bool(config.tracking.enabled) and config.tracking.name == "rerun"   # rerun recordings only
        if merge_now and stamp.get("sweep.rrd") == digest and merged.is_file():
            lines.append(f"merged recording: {shown(merged)} (up to date)")
            merge_now = False
        report_now = not (stamp.get("report.md") == digest and report.is_file())
        if not report_now:
            lines.append(f"report: {shown(report)} (up to date)")
        with contextlib.ExitStack() as stack:
            report_error = None
            merging = self._start(sweep, merge_now, report_now, stack)
            if report_now:
                report_error = self._report(config, sweep, report, lines)
                if report_error is None:
                    stamp["report.md"] = digest
                    results.write_json(stamp, sweep / STAMP)
        if merging is not None:
            try:
                merged, seconds = merging.result()
                lines.insert(0, f"merged recording: {shown(merged)} ({seconds:.1f} s)")
                stamp["sweep.rrd"] = digest
                results.write_json(stamp, sweep / STAMP)
            except Exception as err:   # e.g. a corrupt recording: its message names the run
                missing_outputs.insert(0, f"no merged recording: {type(err).__name__}: {' '.join(str(err).split())}")
        # what the finished sweep was: a resume of the very same call finds it here (resume_finished)
        # as text: an override such as hydra.sweep.subdir=${hydra.job.num} must not be resolved here
        overrides = [str(o) for o in OmegaConf.to_container(config.hydra.overrides.task, resolve=False)
                     + OmegaConf.to_container(config.hydra.overrides.hydra, resolve=False)]
        from .runs import index

        rows = index([sweep])   # every run's status, verified once, for the stamp and the table
        stamp["call"] = {"overrides": _call_key(overrides), "conf": conf_digest(),
                         "config_dirs": config_dirs_digest(overrides), "index": digest,
                         "complete": all(r["status"] == "complete" for r in rows)}
        results.write_json(stamp, sweep / STAMP)
        print_table(sweep, started, rows)
        for line in lines + missing_outputs:
            say(line)
        _pending = None

    def _report(self, config: DictConfig, sweep: Path, out: Path, lines: list[str]) -> Exception | None:
        """Write the sweep's report, comparing what the sweep varied (:func:`sweep_question`); its line,
        or why there is none, goes to ``lines`` / :data:`missing_outputs`. The error, or None."""
        from puma_bench.report import build_report

        question = sweep_question(config, self.question)
        try:
            question = report_question(question["compare"], question["baseline"])
        except ConfigError:
            pass   # a factor settings.REPORT does not list: the report itself says whether it groups by it
        try:
            with slow_step("writing the report", after=False) as step:
                report = build_report([sweep], out, compare=tuple(question["compare"]),
                                      baseline=question["baseline"])
        except Exception as err:  # noqa: BLE001 - any refusal is said in one line; the jobs' results stay
            why = f"{type(err).__name__}: {' '.join(str(err).split())}"
            varied = question["compare"] != list(self.question["compare"])
            missing_outputs.append(
                (f"no report: this sweep varied {', '.join(question['compare'])}, and the report refused to "
                 f"compare it: {why}" if varied else f"no report: {why}")
                + f" (every job's results are there: python -m puma_bench.runs {shown(sweep)})")
            return err
        lines.append(f"report: {shown(report)} ({step.seconds:.1f} s)")
        return None


def swept_keys(config: DictConfig) -> list[str]:
    """The config keys a finished sweep varied: the call's sweep overrides (``hydra.overrides.task``) and
    the sweeper's ``params``, in that order, ``+``/``~`` stripped; Hydra's own keys left out."""
    parser = OverridesParser.create()
    keys = [o.get_key_element().lstrip("+~") for o in parser.parse_overrides(
        [str(o) for o in OmegaConf.to_container(config.hydra.overrides.task, resolve=False)])
            if o.is_sweep_override()]
    params = OmegaConf.to_container(config.hydra.sweeper, resolve=False).get("params") or {}
    keys += [k for k, v in params.items() if parser.parse_overrides([f"{k}={v}"])[0].is_sweep_override()]
    return [k for k in dict.fromkeys(keys) if not k.startswith("hydra")]


def sweep_question(config: DictConfig, question: dict) -> dict:
    """The question the sweep's report answers: the factors the sweep varied (:func:`swept_keys`, but the
    seeds, robot and scenario), those of the configured ``question`` first, each baseline kept for a
    compared factor; the configured question itself when the sweep varied none (a sweep over seeds).
    Not checked here: :func:`report_question` says whether the report takes those factors."""
    swept = [k for k in swept_keys(config) if k not in _NOT_FACTORS]
    if not swept:
        return question
    compare = [k for k in question["compare"] if k in swept] + [k for k in swept if k not in question["compare"]]
    return {"compare": compare, "baseline": {k: v for k, v in question["baseline"].items() if k in compare}}


def _merge(sweep: Path) -> tuple[Path, float]:
    """The sweep's merged recording (puma_bench.tracking.merge) and the seconds it took."""
    with slow_step("merging the recordings", after=False) as step:
        merged = merge_sweep(sweep)
    return merged, step.seconds


def conf_digest() -> str:
    """SHA-256 of every file of the config root (an edited experiment file changes the jobs' configs)."""
    h = hashlib.sha256()
    root = conf_dir()
    for f in sorted(p for p in root.rglob("*") if p.is_file() and "__pycache__" not in p.parts):
        h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def config_dirs_digest(overrides: list[str]) -> str | None:
    """SHA-256 of every file in the call's own config folders (``--config-dir``, ``hydra.searchpath``'s
    ``file://`` entries): an edited experiment of the user's changes the jobs as one of conf/ does."""
    h, found = hashlib.sha256(), False
    for o in overrides:
        if not o.startswith("hydra.searchpath="):
            continue
        for entry in o.split("=", 1)[1].strip("[]").split(","):
            entry = entry.strip().strip("'\"")
            root = Path(entry.removeprefix("file://"))   # Hydra reads a plain path as file:// too
            if not entry.startswith("pkg://") and root.is_dir():
                for f in sorted(p for p in root.rglob("*") if p.is_file()):
                    found = True
                    h.update(str(f.relative_to(root)).encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest() if found else None


def _call_key(overrides) -> list[str]:
    return sorted(o for o in overrides if not o.startswith("-") and not o.startswith("hydra.mode="))


def resume_finished(overrides: list[str]) -> bool:
    """A resume of a sweep that already finished, by the default launcher: the same overrides
    into the same ``hydra.sweep.dir``, the same config files, no run file changed since (and the same code,
    :func:`puma_bench.app.runs.index_digest`), every job complete. Then every job would be skipped and the
    merged recording and the report are current: say so, print the table and return True, in a second
    instead of composing, validating and launching every job again. False (and nothing printed) otherwise.
    Other launchers always take the full path, so their jobs' logs say "skipping" as before."""
    given = [o.split("=", 1)[1] for o in overrides if o.startswith("hydra.sweep.dir=")]
    if len(given) != 1 or any(o.startswith("hydra/launcher=") for o in overrides):
        return False
    from puma_bench.run import results

    from .runs import index_digest

    sweep = Path(given[0])
    try:
        stamp = results.read_json(sweep / STAMP)
        call = stamp["call"]
        if not call["complete"] or call["overrides"] != _call_key(overrides) or call["conf"] != conf_digest() \
                or call.get("config_dirs") != config_dirs_digest(overrides):
            return False
    except (OSError, ValueError, KeyError, TypeError):
        return False
    if not (sweep / "report.md").is_file() or ("sweep.rrd" in stamp and not (sweep / "sweep.rrd").is_file()):
        return False
    if call["index"] != index_digest([sweep]):
        return False
    say(f"resuming {shown(sweep)}: every job is complete with this config and code; nothing to run")
    for d in results.find_runs([sweep]):
        num = d.name.partition("_")[0]
        done = results.read_summary(d) or {}
        say(f"[{num}] skipping {shown(d)}: complete (summary.json present, same config, "
            f"final HV {done.get('final_hv', float('nan')):.4f})")
    print_table(sweep, time.time())
    if "sweep.rrd" in stamp:
        say(f"merged recording: {shown(sweep / 'sweep.rrd')} (up to date)")
    say(f"report: {shown(sweep / 'report.md')} (up to date)")
    return True


def print_table(sweep: Path, started: float | None = None, rows: list[dict] | None = None) -> None:
    """The sweep's jobs, one line each: job, overrides, final HV, archive HV, time (s), status
    (``complete (kept)``: finished before this call started, skipped). ``rows``: the sweep's
    :func:`puma_bench.app.runs.index`, if the caller has it."""
    from .runs import format_table, index

    rows = index([sweep]) if rows is None else [dict(r) for r in rows]
    for r in rows:
        num, _, overrides = Path(r["path"]).name.partition("_")
        r["job"], r["overrides"] = (int(num), overrides) if num.isdigit() else (None, Path(r["path"]).name)
        if r["status"] == "complete" and started is not None:
            try:
                kept = (Path(r["path"]) / "summary.json").stat().st_mtime < started
            except OSError:
                kept = False
            r["status"] = "complete (kept)" if kept else "complete"
        elif r["status"] != "complete" and r["reason"]:
            r["status"] = f"{r['status']}: {r['reason'][:60]}"
    rows.sort(key=lambda r: (r["job"] is None, r["job"] or 0))
    n = {s: sum(r["status"].startswith(s) for r in rows) for s in ("complete", "failed", "incomplete", "corrupt")}
    say(f"sweep {shown(sweep)}: {len(rows)} job(s), " + ", ".join(f"{k} {s}" for s, k in n.items() if k))
    if rows:
        say(format_table(rows, ("job", "overrides", "final_hv", "archive_hv", "wall_time", "status"),
                         headers={"final_hv": "final HV", "archive_hv": "archive HV", "wall_time": "time (s)"}))


def print_pending_table() -> None:
    """After a sweep Hydra ended early (a job failed, so no ``on_multirun_end``): its jobs' table, and why
    there is no report."""
    global _pending
    if _pending is None:
        return
    sweep, started = _pending
    _pending = None
    try:
        print_table(sweep, started)
    except Exception as exc:  # noqa: BLE001 - the table must not hide the sweep's own error
        say(f"(no job table: {type(exc).__name__}: {exc})")
        return
    if _end_error is not None:
        say(f"no merged recording or report: the sweep's end failed: {type(_end_error).__name__}: "
            f"{' '.join(str(_end_error).split())}")
        missing_outputs.append("the sweep's end failed")
        return
    say(f"no merged recording or report: a job did not finish; fix it and re-run the same command "
        f"(finished jobs are skipped), or: python -m puma_bench.report {shown(sweep)}")
