"""What a call will write, checked before Hydra creates anything: its folder (new, or its own
resumable output: :mod:`puma_bench.app.folders`), the sweep's size and the launcher options we pass.

:func:`claim` returns the overrides that pin the folder it created (a time-stamped name is created
exclusively, so two calls in the same second get two folders) and, for a sweep, the held folder lock.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from hydra import compose, initialize_config_dir
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import ChoiceSweep, RangeSweep
from omegaconf import OmegaConf

from puma_bench.core.paths import conf_dir, load_group
from puma_bench.report.manifest import check as check_output
from puma_bench.run import results
from puma_bench.run.results import remove_stale_tmp

from .callbacks import conf_digest, config_dirs_digest, report_question
from .config import ConfigError, job_config
from .folders import CALL, FolderError, FolderLock, check_target, create_unique


def _n_values(override) -> int:
    """How many values a sweep override takes, without expanding a range (O(1))."""
    value = override.value()
    if isinstance(value, RangeSweep):
        start, stop, step = value.start, value.stop, value.step
        return max(0, math.ceil((stop - start) / step)) if step else 0
    if isinstance(value, ChoiceSweep):
        return len(value.list)
    return sum(1 for _ in override.sweep_string_iterator())


def count_jobs(overrides: list[str], params: dict | None, arms: dict | None = None) -> int:
    """Jobs of the sweep, as the app's sweeper expands it (:class:`puma_bench.app.study.StudySweeper`):
    with ``arms`` (the study), the length of the very job list it runs (:func:`~puma_bench.app.study.study_jobs`:
    Hydra's ``BasicSweeper.split_arguments`` per arm, a job listed by two arms once); without, the size
    of Hydra's ``split_arguments`` product over the sweeper's ``params`` then the call's overrides (a
    later value of a key replaces an earlier one, as there), counted per key without expanding a range (O(1))."""
    parser = OverridesParser.create()
    if arms and any(arms.values()):
        from .study import study_jobs  # after Hydra's plugin scan (tests/test_layers.py, DEFERRED)

        return len(study_jobs(params, arms, list(overrides), parser))
    sizes: dict[str, int] = {}
    for o in parser.parse_overrides([f"{k}={v}" for k, v in (params or {}).items()] + list(overrides)):
        sizes[o.get_key_element()] = _n_values(o) if o.is_sweep_override() else 1
    return math.prod(sizes.values())


def _first(override) -> str:
    """A sweep's first value, without expanding a range (Hydra's iterator builds the whole list)."""
    value = override.value()
    if isinstance(value, RangeSweep) and not value.shuffle:
        return str(value.start)
    return next(iter(override.sweep_string_iterator()))


def _base(overrides: list[str]):
    """The composed config (with Hydra's) of the call's fixed values and each sweep's first value."""
    parsed = OverridesParser.create().parse_overrides(overrides)
    base = [o.input_line for o in parsed if not o.is_sweep_override()]
    base += [f"{o.get_key_element()}={_first(o)}" for o in parsed if o.is_sweep_override()]
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        return compose("config", overrides=base, return_hydra_config=True)


def _quote(path: Path) -> str:
    return "'" + str(path).replace("\\", "\\\\").replace("'", "\\'") + "'"


def check_launcher(hydra_cfg: Any) -> None:
    """The launcher options we pass: the app's n_jobs and lockstep are auto or >= 1; joblib's n_jobs a non-zero
    integer (-1: every core)."""
    launcher = hydra_cfg.get("launcher") or {}
    if str(launcher.get("_target_", "")).endswith("PoolLauncher"):
        n = launcher.get("n_jobs")
        if n != "auto" and (isinstance(n, bool) or not isinstance(n, int) or n < 1):
            raise ConfigError(f"hydra.launcher.n_jobs must be 'auto' (one per core) or an integer >= 1, got {n!r}")
        k = launcher.get("lockstep", "auto")
        if k != "auto" and (isinstance(k, bool) or not isinstance(k, int) or k < 1):
            raise ConfigError(f"hydra.launcher.lockstep must be 'auto' (groups of up to 16) or an integer >= 1 "
                              f"(1: one job after another), got {k!r}")
    if "joblib" in str(launcher.get("_target_", "")):
        n = launcher.get("n_jobs")
        if isinstance(n, bool) or not isinstance(n, int) or n == 0:
            raise ConfigError(f"hydra.launcher.n_jobs must be a non-zero integer (k workers, or -1 for every core), "
                              f"got {n!r}")


def claim(overrides: list[str], multirun: bool, yes: bool) -> tuple[list[str], FolderLock | None]:
    """Check and claim the call's output folder (see the module doc); FolderError / ConfigError
    otherwise. Returns (extra overrides to pass to Hydra, the sweep's held lock or None)."""
    cfg = _base(overrides)
    hydra_cfg = cfg.hydra
    outputs = (hydra_cfg.get("callbacks") or {}).get("sweep_outputs")
    if outputs is not None:   # the report's question: Hydra builds the callbacks for a single run too
        question = report_question(outputs.get("compare"), outputs.get("baseline"))
        if str(outputs.get("_target_", "")).endswith("StudyOutputs"):
            from .study import study_question  # after Hydra's plugin scan (tests/test_layers.py, DEFERRED)

            study_question(question)
            report = (cfg.get("study") or {}).get("report")
            if report:   # before hours of runs: a report path it may write (report.manifest)
                check_output(Path(str(report)))
    if multirun:
        check_launcher(hydra_cfg)
        sweeper = OmegaConf.to_container(hydra_cfg.sweeper, resolve=False)
        n = count_jobs(overrides, sweeper.get("params"), sweeper.get("arms"))
        limit = int(cfg["max_jobs"])   # checked (settings.RUN) before this runs
        if n > limit and not yes:
            raise ConfigError(f"the sweep has {n} jobs, more than max_jobs={limit}: add --yes to run it, "
                              f"or raise max_jobs")
        check_subdir(str(OmegaConf.to_container(hydra_cfg.sweep, resolve=False).get("subdir") or ""), n)
        dirname = OmegaConf.to_container(hydra_cfg.job.config.override_dirname, resolve=False)
        check_job_names(str(OmegaConf.to_container(hydra_cfg.sweep, resolve=False).get("subdir") or ""),
                        overrides, list(dirname.get("exclude_keys") or []), n,
                        {k: str(dirname.get(k) or "") for k in ("kv_sep", "item_sep")})
    check_hydra_files(hydra_cfg)
    key = "hydra.sweep.dir" if multirun else "hydra.run.dir"
    section = hydra_cfg.sweep if multirun else hydra_cfg.run
    raw = str(OmegaConf.to_container(section, resolve=False)["dir"])
    folder = Path(str(section.dir))
    extra: list[str] = []
    # the recording a run folder of ours may hold: tracking=none has no file, the rerun tracker's name then
    recording = str(cfg.tracking.get("file") or load_group("tracking", "rerun")["file"])
    try:
        if "${now:" in raw:
            # a time-stamped name: created exclusively; a call in the same second takes the next free name
            folder = create_unique(folder)
            extra.append(f"{key}={_quote(folder)}")
        else:
            check_target(folder, "sweep" if multirun else "run", key, recording)
        # held before Hydra writes anything (its .hydra/): a second call on the folder is refused untouched
        lock = FolderLock(folder, "sweep" if multirun else "run").acquire()
        if multirun:
            check_sweep_call(folder, overrides, key, _digest(cfg))
        else:
            check_run_config(folder, cfg, key)
    except OSError as err:   # e.g. under /proc, a file on the way, no permission: one line, nothing written
        raise FolderError(f"{key}={folder}: cannot make or write this folder ({err.strerror or err}); choose "
                          "another") from None
    except FolderError:
        if "lock" in locals():
            lock.release()
        raise
    remove_stale_tmp(folder)
    return extra, lock


def check_run_config(folder: Path, cfg, key: str) -> None:
    """FolderError if ``folder`` holds a complete run of another config: a second single run into an
    occupied ``hydra.run.dir`` would replace it (a run of the same config is skipped, one of ours that did not
    finish is recomputed)."""
    done = results.read_summary(folder) if (folder / results.SUMMARY).is_file() else None
    if done is None:
        return
    if done.get("config_digest") != _digest(cfg):
        labels = ", ".join(f"{k}={done[k]}" for k in ("experiment", "operators", "seed") if k in done)
        raise FolderError(f"{key}={folder} holds a complete run of another config ({labels}); choose a new "
                          "folder (a run is never overwritten)")


def _digest(cfg) -> str:
    """The config digest (:func:`puma_bench.run.results.config_digest`) of a composed call's job config."""
    return results.config_digest(job_config(cfg))


def _call_of(overrides: list[str]) -> list[str]:
    """What makes a sweep's jobs: its overrides but how and where it runs (launcher, sweep folder, mode)."""
    skip = ("hydra/launcher=", "hydra.launcher.", "hydra.sweep.dir=", "hydra.mode=")
    return sorted(o for o in overrides if not o.startswith("-") and not o.lstrip("+~").startswith(skip))


def check_sweep_call(folder: Path, overrides: list[str], key: str, base: str | None = None) -> None:
    """FolderError if the sweep folder holds complete runs of another call (other overrides, config files, or
    resolved config ``base``): its job folders are named by job number, so this call's jobs would be written
    over them.
    Otherwise the call is recorded in ``<folder>/.sweep_call.json`` for the next one to compare."""
    # base: the resolved config of the first job (a value read from the environment, ${oc.env:...}, counts)
    call = {"overrides": _call_of(overrides), "conf": conf_digest(), "config_dirs": config_dirs_digest(overrides),
            "base": base}
    try:
        before = results.read_json(folder / CALL)
    except (OSError, ValueError):
        before = None
    if not isinstance(before, dict):   # absent, or not one of ours any more: nothing to compare with
        before = None
    else:   # a record from before a field existed has it as None
        before = {k: before.get(k) for k in call}
    if before is not None and before != call:
        complete = [d for d in results.find_runs([folder]) if (d / results.SUMMARY).is_file()]
        if complete:
            same_but_path = ([o for o in before.get("overrides") or [] if not o.startswith("hydra.searchpath=")]
                             == [o for o in call["overrides"] if not o.startswith("hydra.searchpath=")])
            what = ("another --config-dir / hydra.searchpath" if before.get("overrides") != call["overrides"]
                    and same_but_path else
                    "the overrides " + " ".join(before.get("overrides") or [])
                    if before.get("overrides") != call["overrides"] else
                    "other files in its --config-dir" if before.get("config_dirs") != call["config_dirs"] else
                    "other config files" if before.get("conf") != call["conf"] else
                    "another resolved config (a value read from the environment?)")
            raise FolderError(f"{key}={folder} holds {len(complete)} complete run(s) of another sweep (made with "
                              f"{what}); resume it as it was called, or choose a new folder (a run is never "
                              "overwritten)")
    if before != call:
        results.write_json(call, folder / CALL)


def check_subdir(subdir: str, n_jobs: int) -> None:
    """ConfigError unless ``hydra.sweep.subdir`` keeps every job's folder inside the sweep folder (no ``..``,
    not absolute) and, for more than one job, apart from the others (it names the job by
    ``${hydra.job.num}`` or ``${hydra.job.override_dirname}``): two jobs in one folder would overwrite each
    other, a folder outside the sweep could be the user's."""
    if subdir.startswith("/") or ".." in Path(subdir).parts:
        raise ConfigError(f"hydra.sweep.subdir must stay inside the sweep folder (no .. and not an absolute path), "
                          f"got {subdir!r}")
    other = subdir.replace("${hydra.job.num}", "").replace("${hydra.job.override_dirname}", "")
    if "${" in other:   # an interpolation could resolve to anything (an absolute path, ../..): not checkable here
        raise ConfigError(f"hydra.sweep.subdir may interpolate only ${{hydra.job.num}} and "
                          f"${{hydra.job.override_dirname}}, got {subdir!r}")
    if n_jobs > 1 and not any(k in subdir for k in ("${hydra.job.num}", "${hydra.job.override_dirname}")):
        raise ConfigError(f"hydra.sweep.subdir must give each of the {n_jobs} jobs its own folder: put "
                          f"${{hydra.job.num}} or ${{hydra.job.override_dirname}} in it, got {subdir!r}")


def check_job_names(subdir: str, overrides: list[str], exclude: list[str], n_jobs: int,
                    seps: dict[str, str] | None = None) -> None:
    """With ``${hydra.job.override_dirname}`` in the subdir, the job folders are named by the overrides:
    ConfigError if a value in the name holds a ``../`` segment or the name's separators a ``/`` (a folder
    outside the sweep: Hydra writes its ``.hydra/`` there before any job of ours runs) or, without
    ``${hydra.job.num}``, if a swept key is left out of the name (``exclude_keys``: two jobs, one folder). A
    ``/`` alone only nests the folder inside the sweep (a viewer URL as a value)."""
    if "${hydra.job.override_dirname}" not in subdir:
        return
    for name, sep in (seps or {}).items():
        if "/" in sep or "\\" in sep:
            raise ConfigError(f"hydra.job.config.override_dirname.{name} must not hold a path separator, got {sep!r}")
    numbered = "${hydra.job.num}" in subdir
    for o in OverridesParser.create().parse_overrides(overrides):
        key = o.get_key_element().lstrip("+~")   # Hydra leaves keys out of the name by their bare name
        if key.startswith(("hydra.", "hydra/")) or key in exclude:
            if o.is_sweep_override() and key in exclude and n_jobs > 1 and not numbered:
                raise ConfigError(f"hydra.sweep.subdir names the jobs by their overrides, but the swept key {key} "
                                  "is in hydra.job.config.override_dirname.exclude_keys: jobs would share a folder; "
                                  "put ${hydra.job.num} in the subdir")
            continue
        values = list(o.sweep_string_iterator()) if o.is_sweep_override() else [o.input_line.split("=", 1)[1]]
        if any(".." in v.split("/")[1:] or v.endswith("..") for v in values):   # a '..' path segment in the name
            raise ConfigError(f"hydra.sweep.subdir names the jobs by their overrides, and {o.input_line} holds a "
                              "'../': its job folder would lie outside the sweep; give the value without it, or name "
                              "the jobs by number only: hydra.sweep.subdir='${hydra.job.num}'")


def check_hydra_files(hydra_cfg) -> None:
    """ConfigError unless Hydra writes only the files a run folder of the suite's may hold: its config in
    ``.hydra/`` (``hydra.output_subdir``) and the job's log ``puma_bench.log`` (``hydra.job.name``): another
    name would be written wherever it points (``../mine``) and make the folder look foreign to a resume."""
    sub = OmegaConf.to_container(hydra_cfg, resolve=False).get("output_subdir")
    if sub != ".hydra":
        raise ConfigError(f"hydra.output_subdir must be .hydra (a run folder's config, which resume and verification "
                          f"read), got {sub!r}")
    name = OmegaConf.to_container(hydra_cfg.job, resolve=False).get("name")
    if name != "puma_bench":
        raise ConfigError(f"hydra.job.name must be puma_bench (the job's log, puma_bench.log, in its run folder), "
                          f"got {name!r}")
    handlers = (OmegaConf.to_container(hydra_cfg.job_logging, resolve=False) or {}).get("handlers") or {}
    for hname, handler in handlers.items():
        filename = handler.get("filename") if isinstance(handler, dict) else None
        if filename is not None and filename != "${hydra.runtime.output_dir}/${hydra.job.name}.log":
            raise ConfigError(f"hydra.job_logging.handlers.{hname}.filename must be the run folder's log "
                              f"(${{hydra.runtime.output_dir}}/${{hydra.job.name}}.log), got {filename!r}")


__all__ = ["FolderError", "claim", "check_subdir", "check_job_names", "count_jobs", "check_launcher"]
