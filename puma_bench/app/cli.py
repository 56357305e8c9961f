"""The experiment app: ``python -m puma_bench [experiment=NAME] [key=value ...]`` (Hydra).

One sweep rule: any swept value makes the call a multirun, ``--multirun`` optional. A sweep is a
comma list (``pop_size=8,12``), an integer range ``key=a..b`` (inclusive, as users write it:
``seed=0..9`` is ``seed=range(0,10)``) or Hydra's ``range()``/``choice()``/``glob()``; a list in
brackets (``robot.torque_limits=[1,2,3]``) or a quoted string (``key='a,b'``) is one value.
Configs are validated before Hydra creates any folder: a bad value prints one line naming the key
and the allowed range, and exits with status 2.
"""

from __future__ import annotations

import functools
import itertools
import re
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

import hydra
import yaml
from hydra import compose, initialize_config_dir
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import RangeSweep
from hydra.errors import HydraException
from hydra.types import RunMode
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from puma_bench.core.lifecycle import die_with_parent, mark_parent
from puma_bench.core.paths import conf_dir, to_plain
from puma_bench.core.threads import resolve_num_threads
from puma_bench.optimise.backends import available_backends
from puma_bench.tracking.mlflow_tracker import MlflowTracker
from puma_bench.tracking.rerun_tracker import RerunTracker, disable_analytics, is_light

from . import completion, gathering
from .callbacks import missing_outputs, print_pending_table, resume_finished
from .config import ConfigError, check_memory, job_config, memory_free, validate
from .console import job_say, shown, slow_step
from .hydra_keys import (  # noqa: F401 (UsageError, _interrupted re-exported)
    UsageError,
    _interrupted,
    check_config_flags,
    check_hydra_additions,
    check_hydra_sweeps,
    explain,
)
from .searchpath import register as _register_backend_configs

_RANGE = re.compile(r"^(?P<key>[+~]{0,2}[A-Za-z_][\w./@-]*)=(?P<a>-?\d+)\.\.(?P<b>-?\d+)$")
_RANGEISH = re.compile(r"^(?P<key>[+~]{0,2}[A-Za-z_][\w./@-]*)=(?P<value>-?\d*\.\.-?\d*)$")
_NO_VALIDATION = {"--help", "-h", "--hydra-help", "--cfg", "-c", "--info", "-i", "--shell-completion", "-sc",
                  "--version"}
_CONFIG_DIR = {"--config-dir", "-cd"}   # validated and claimed as any call: the dir joins the search path
_MULTIRUN = {"-m", "--multirun"}


def rewrite_ranges(args: list[str], multirun: bool = True) -> list[str]:
    """Turn every ``key=a..b`` into ``key=range(a,b+1)``, adding ``--multirun`` if any was found
    (``multirun`` false: the call only shows a config (--cfg, --info, --help), where a range is an error)."""
    out, found = [], False
    for arg in args:
        m = _RANGE.match(arg)
        if m:
            a, b = int(m["a"]), int(m["b"])
            if b < a:
                raise UsageError(f"{m['key']}={a}..{b}: an inclusive range a..b needs a <= b")
            out.append(f"{m['key']}=range({a},{b + 1})")
            found = True
        elif _RANGEISH.match(arg):
            raise UsageError(f"{arg}: malformed range; write key=a..b with integers a <= b (e.g. seed=0..9)")
        else:
            out.append(arg)
    if found and not multirun:
        raise UsageError("a range key=a..b makes a sweep, but --cfg / --info / --help show one config: "
                         "give a single value")
    if found and not _MULTIRUN & set(out):
        out.insert(0, "--multirun")
    return out


def plain_group_choices(args: list[str]) -> list[str]:
    """``+group=option`` / ``++group=option`` -> ``group=option`` for a group of conf/config.yaml's defaults
    list (``+experiment=smoke``, as Hydra's docs write an experiment): Hydra refuses to add a group
    that already has a value ("Multiple values for experiment"), and the same choice without ``+`` is
    what the user means; so both spellings name the same run folders too."""
    out = []
    for arg in args:
        key, sep, value = arg.partition("=")
        name = key.lstrip("+")
        if sep and key.startswith("+") and "." not in name and "@" not in name and name in _default_groups():
            arg = f"{name}={value}"
        out.append(arg)
    return out


@functools.cache
def _default_groups() -> frozenset[str]:
    """The config groups conf/config.yaml's defaults list gives a value (``experiment``, ``robot``, ...)."""
    defaults = yaml.safe_load((conf_dir() / "config.yaml").read_text()).get("defaults") or []
    names = [next(iter(d)) for d in defaults if isinstance(d, dict)]
    return frozenset(n for n in names if not n.startswith("override"))


def is_sweep(overrides: list[str]) -> bool:
    """True if an override sweeps (Hydra's parser decides: ``a,b``, ``range()``, ``choice()``, ``glob()``;
    ``[a,b]`` and ``'a,b'`` are single values). Raises Hydra's parse error on a malformed override."""
    return any(o.is_sweep_override() for o in OverridesParser.create().parse_overrides(overrides))


def check_backend(overrides: list[str]) -> None:
    """``backend=NAME`` (or a sweep of names) must name an installed back end: one line naming them
    (Hydra's own message would list the config files over several lines)."""
    for o in OverridesParser.create().parse_overrides(overrides):
        if o.get_key_element().lstrip("+~") != "backend" or o.is_delete():
            continue
        for name in (o.sweep_string_iterator() if o.is_sweep_override() else [o.get_value_element_as_str()]):
            if name not in available_backends():
                raise UsageError(f"backend={name}: unknown back end; allowed: {', '.join(available_backends())} "
                                 f"(installed in the entry-point group puma_bench.backends)")


def check_sweeper(overrides: list[str]) -> None:
    """``hydra/sweeper=optuna`` is refused in one line: the plugin (hydra-optuna-sweeper, last released for
    Hydra 1.x) pins optuna < 3, the suite's Optuna back end needs optuna >= 5 (pyproject.toml), so the two
    cannot be installed together; the suite's own Optuna path is ``backend=optuna``."""
    for o in OverridesParser.create().parse_overrides(overrides):
        if o.get_key_element().lstrip("+~") != "hydra/sweeper" or o.is_delete():
            continue
        if "optuna" in (o.sweep_string_iterator() if o.is_sweep_override() else [o.get_value_element_as_str()]):
            raise UsageError("hydra/sweeper=optuna: Hydra's Optuna sweeper plugin requires optuna < 3 and puma_bench "
                             "optuna >= 5, so it cannot be installed here; use backend=optuna (e.g. backend=optuna "
                             "algorithm=tpe seed=0..9) to tune with Optuna")


def _configs_to_check(overrides: list[str]):
    """The configs the call would run, every combination of the swept values (Hydra's and the
    experiment's own ``hydra.sweeper.params``), Hydra's parser expanding each sweep. Hydra composes
    once per combination of swept config *groups* (``operators=a,b``); the swept values of plain
    keys (``pop_size=20..400``) are set on a copy of that config, so a long sweep costs no composes."""
    parser = OverridesParser.create()
    parsed = parser.parse_overrides(overrides)
    fixed = [o.input_line for o in parsed if not o.is_sweep_override()]
    sweeps = {o.get_key_element(): _sweep_values(o) for o in parsed if o.is_sweep_override()}
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        base = fixed + [f"{k}={v[0]}" for k, v in sweeps.items()]
        cfg = compose("config", overrides=base, return_hydra_config=True)
        params = cfg.hydra.sweeper.get("params") or {}
        yield cfg
        from_params = False
        for key, value in params.items():
            if key not in sweeps:
                from_params = True
                param = parser.parse_overrides([f"{key}={value}"])[0]
                sweeps[key] = (list(param.sweep_string_iterator()) if param.is_sweep_override()
                               else [param.get_value_element_as_str()])
        if not sweeps:
            return
        groups = {k: v for k, v in sweeps.items() if _is_group(k)}
        # Hydra's own keys are not ours to check; a seed never makes a config invalid beyond its own
        # range, so each seed is checked once (with the first combination), not with every combination
        plain = {k: v for k, v in sweeps.items() if k not in groups and not k.startswith("hydra.") and k != "seed"}
        seeds = sweeps.get("seed", [])

        def with_values(composed, keys, values):
            job = composed.copy()
            for key, value in zip(keys, values):
                OmegaConf.update(job, key.lstrip("+"), parser.parse_override(f"{key}={value}").value(),
                                 merge=True, force_add=key.startswith("+"))
            return job

        for i, gcombo in enumerate(itertools.product(*groups.values())):
            if i == 0 and not from_params:   # the base compose is this combination (every sweep at its first value)
                composed = cfg
            else:
                composed = compose("config", overrides=fixed + [f"{k}={v}" for k, v in zip(groups, gcombo)]
                                   + [f"{k}={v[0]}" for k, v in plain.items()] + [f"seed={s}" for s in seeds[:1]])
            for combo in itertools.product(*plain.values()):
                yield with_values(composed, plain, combo)
            if i == 0:
                for seed in seeds[1:]:
                    yield with_values(composed, ["seed"], [seed])


def _sweep_values(override) -> list[str]:
    """The values of a sweep override to validate. A seed range is checked at its two ends only: a
    seed's validity is its range, so ``seed=0..1000000`` costs two checks, not a million (O(1))."""
    value = override.value()
    if override.get_key_element() == "seed" and isinstance(value, RangeSweep) and value.step == 1 \
            and isinstance(value.start, int) and isinstance(value.stop, int) and value.stop > value.start + 1:
        return [str(value.start), str(value.stop - 1)]
    return list(override.sweep_string_iterator())


def _is_group(key: str) -> bool:
    """A config group of the app (``operators``, ``robot``, ``experiment``, ...), or one of Hydra's."""
    key = key.lstrip("+~").split("@")[0]
    return (conf_dir() / key).is_dir() or key.startswith("hydra/")


def check_overrides(overrides: list[str]) -> bool:
    """Validate every config the call would run; True if the experiment sweeps by itself
    (``hydra.sweeper.params``), i.e. the call is a multirun even without ``-m``."""
    sweeps_itself, arms = False, {}
    free = memory_free()   # once: a long sweep validates thousands of configs
    for cfg in _configs_to_check(overrides):
        if "hydra" in cfg:
            check_hydra_additions(overrides, cfg.hydra)
            sweeper = OmegaConf.to_container(cfg.hydra, resolve=False).get("sweeper") or {}
            sweeps_itself = bool(sweeper.get("params"))
            arms = sweeper.get("arms") or {}
        job = job_config(cfg)
        validate(job)
        check_memory(job, free)
    if arms:   # the study sweeper (puma_bench.app.study): every arm's configs too
        from .study import arm_overrides  # after Hydra's plugin scan (tests/test_layers.py, DEFERRED)

        for arm in (a for a in arms.values() if a):
            for cfg in _configs_to_check(arm_overrides(arm, overrides)):
                validate(job_config(cfg))
    return sweeps_itself


def _task(cfg: DictConfig) -> float | None:
    from .folders import FolderError, FolderLock

    hc = HydraConfig.get()
    if "joblib" in str(hc.launcher.get("_target_", "")):
        die_with_parent()   # a local worker; a Slurm job outlives the submitting process by design
    run_dir = Path(hc.runtime.output_dir)
    sweep_dir = Path(hc.runtime.cwd) / hc.sweep.dir   # relative to where the call started (hydra.job.chdir)
    if hc.mode == RunMode.MULTIRUN and (not run_dir.resolve().is_relative_to(sweep_dir.resolve())
                                        or run_dir.resolve() == sweep_dir.resolve()):
        # a swept value can put ".." into the subdir (${hydra.job.override_dirname}): never a folder outside
        print(f"puma_bench: error: job folder {run_dir} is outside hydra.sweep.dir={hc.sweep.dir}; a swept value "
              "may not hold '..' or '/'", file=sys.stderr)
        raise SystemExit(2)
    # a single run's folder was locked by the pre-flight before Hydra wrote into it: this process holds it
    own = next((h for h in _HELD if h is not None and h.folder.resolve() == (Path(hc.runtime.cwd) / run_dir).resolve()),
               None)
    try:
        lock = own or FolderLock(run_dir, "run").acquire()
    except FolderError as err:
        print(f"puma_bench: error: {err}", file=sys.stderr)
        raise SystemExit(2) from None
    held = own is None
    try:
        job = _prepare(cfg, hc, run_dir)
        if not isinstance(job, Job):
            return job                      # complete already: its final HV
        if (group := gathering.collecting()) is not None:
            held = False                    # the group releases the folder when the run is over
            return group.add(job, lock)
        return job.run()
    finally:
        if held:
            lock.release()


def _prepare(cfg: DictConfig, hc, run_dir: Path) -> Job | float:
    """What a job does before it runs: the final HV of a run that is complete already (skipped), or the
    :class:`Job` to run (its config resolved, the kernel compiled or loaded, its trackers made)."""
    from puma_bench.run import results

    # in a sweep every line of the job says which job it is, [3], whichever launcher interleaves them
    job_num = hc.job.num if hc.mode == RunMode.MULTIRUN else None
    say = job_say(job_num)
    plain = to_plain(cfg)
    digest = results.config_digest(plain)
    done = results.read_summary(run_dir)
    if done is not None and done.get("config_digest") == digest:
        say(f"skipping {shown(run_dir)}: complete (summary.json present, same config, final HV {done['final_hv']:.4f})")
        return done["final_hv"]
    if done is not None:
        say(f"recomputing {shown(run_dir)}: its summary.json was made with a different config")
    elif (status := results.run_status(run_dir))[0] == "corrupt":
        say(f"recomputing {shown(run_dir)}: corrupt ({status[1]})")
    plain["num_threads"] = resolve_num_threads(plain["num_threads"], hc.launcher)  # auto: from the launcher, cores
    if plain["evaluator"] == "numba":
        from puma_bench.dynamics import kernel

        parallel = int(plain["num_threads"]) > 1
        if not kernel.is_compiled_cached(parallel=parallel):
            say("compiling the simulation kernel (first run only) ...")
            say(f"compiled in {kernel.warmup(parallel=parallel):.1f} s")
    trackers = []
    if plain["tracking"]["enabled"] and plain["tracking"]["name"] == "mlflow":   # a sweep's runs: one parent run
        trackers.append(MlflowTracker(plain["tracking"], sweep=hc.sweep.dir if hc.mode == RunMode.MULTIRUN else None))
    elif plain["tracking"]["enabled"]:
        light = hc.mode == RunMode.MULTIRUN and is_light(plain["tracking"], hc.job.num)  # a big sweep stays small
        trackers.append(RerunTracker(plain["tracking"], light=light))
    command = " ".join(["python -m puma_bench", *hc.overrides.task])
    config_yaml = OmegaConf.to_yaml(cfg) if trackers else ""   # only trackers show it (.hydra/ has the file)
    return Job(plain=plain, run_dir=run_dir, trackers=trackers, config_yaml=config_yaml, command=command,
               digest=digest, job_num=job_num)


@dataclass
class Job:
    """A prepared job: :meth:`run` runs it (alone, or in a lockstep group with its ``evaluate``), writes its
    folder (or error.json) and says its last line."""

    plain: dict
    run_dir: Path
    trackers: list
    config_yaml: str
    command: str
    digest: str
    job_num: int | None

    def run(self, evaluate=None, say=None) -> float:
        from puma_bench.run import results
        from puma_bench.run.run import execute

        say = say or job_say(self.job_num)
        try:
            summary = execute(self.plain, self.run_dir, trackers=self.trackers, config_yaml=self.config_yaml,
                              command=self.command, extra={"config_digest": self.digest}, say=say, evaluate=evaluate)
        except BaseException as err:
            try:
                results.write_json({"type": type(err).__name__, "message": str(err),
                                    "traceback": traceback.format_exc()}, self.run_dir / results.ERROR)
            except OSError:
                pass   # e.g. the disk is full: the one line below still says why
            if results.is_disk_full(err):
                print(f"puma_bench: error: No space left on device: {self.run_dir}", file=sys.stderr)
                raise SystemExit(1) from None
            raise
        extra = "  (the paper, MATLAB R2012a: 0.3341 s)" if self.plain["experiment_name"] == "paper" else ""
        say(f"done: final HV {summary['final_hv']:.4f}, archive HV {summary['final_archive_hv']:.4f}, "
            f"elapsed time {summary['wall_time']:.4f} s{extra}; results in {shown(self.run_dir)}")
        return summary["final_hv"]


_app = hydra.main(version_base="1.3", config_path=str(conf_dir()), config_name="config")(_task)


_HELD = []   # the call's folder lock (a sweep's, or a single run's), held until the process exits


def config_dir_overrides(args: list[str]) -> tuple[list[str], list[str]]:
    """(args without ``--config-dir DIR`` / ``-cd DIR`` / ``--config-dir=DIR``, the override that puts DIR on
    the validation's search path as Hydra puts it on the run's). The call is then validated and its folder
    claimed as any other's: before, ``--config-dir`` switched both off (a user folder overwritten)."""
    rest, dirs, i = [], [], 0
    while i < len(args):
        a = args[i]
        flag, eq, value = a.partition("=")
        if flag in _CONFIG_DIR and eq:
            dirs.append(value)
        elif a in _CONFIG_DIR and i + 1 < len(args):
            dirs.append(args[i + 1])
            i += 1
        else:
            rest.append(a)
        i += 1
    if not dirs:
        return rest, []
    paths = [f"file://{Path(d).absolute()}" for d in dirs]
    given = [a for a in rest if a.startswith("hydra.searchpath=")]
    if given:   # the call's own search path, with the dirs first
        inner = given[-1].split("=", 1)[1].strip().removeprefix("[").removesuffix("]")
        paths += [inner] if inner else []
        rest = [a for a in rest if a not in given]
    return rest, [f"hydra.searchpath=[{','.join(paths)}]"]


def main(argv: list[str] | None = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    _register_backend_configs()  # installed back ends' conf/backend/<name>.yaml (docs/backend.md)
    if completion.FLAGS & set(args):   # python -m puma_bench's own script; a query made readable to Hydra
        args = completion.handle(args)
        if args is None:
            return
    yes = "--yes" in args
    args = [a for a in args if a != "--yes"]
    extra: list[str] = []   # what the pre-flight adds (the time-stamped folder it made)
    try:
        check_config_flags(args)
        inspect_only = bool(_NO_VALIDATION & set(args))
        args = rewrite_ranges(plain_group_choices(args), multirun=not inspect_only)
        plain, searchpath = config_dir_overrides(args)
        overrides = [a for a in plain if not a.startswith("-") and (not inspect_only or "=" in a)] + searchpath
        check_sweeper(overrides)
        check_hydra_sweeps(overrides)
        if inspect_only and is_sweep(overrides) and not _MULTIRUN & set(args):
            raise UsageError("a sweep (a,b or a..b) makes several configs, but --cfg / --info / --help show "
                             "one config: give a single value")
        if not inspect_only:
            check_backend(overrides)
            if resume_finished(overrides):   # a finished sweep run again: nothing to validate or launch
                return

            with slow_step("validating the configs") as step:   # a long sweep's check takes seconds
                sweeps_itself = check_overrides(overrides)
                step.done = "configs valid"
            if (sweeps_itself or is_sweep(overrides)) and not _MULTIRUN & set(args):
                args.insert(0, "--multirun")  # a comma list, or an experiment that sweeps (compare)
            from .preflight import claim

            extra, lock = claim(overrides, bool(_MULTIRUN & set(args)), yes)
            args += extra
            _HELD.append(lock)
            mark_parent()   # workers of this call exit if this process dies (puma_bench.core.lifecycle)
    except (UsageError, ConfigError, HydraException, OmegaConfBaseException, KeyboardInterrupt) as err:
        if _interrupted(err):   # Ctrl-C while the configs are checked (OmegaConf may re-raise it as its own)
            print("puma_bench: interrupted (Ctrl-C) before any job started: nothing was run", file=sys.stderr)
            raise SystemExit(130) from None
        # ours name the key; Hydra's name the unknown group option / key or the parse error
        print(f"puma_bench: error: {explain(err, args)}", file=sys.stderr)
        raise SystemExit(2) from None
    if not inspect_only:
        disable_analytics()   # rerun 0.41 reads ~/.config/rerun/analytics.json; only once the call is valid
    if _MULTIRUN & set(args):  # argparse takes no flag between overrides: put it first
        args = ["--multirun"] + [a for a in args if a not in _MULTIRUN]
    sys.argv = [sys.argv[0]] + args
    from .study import register_sweeper  # after Hydra's plugin scan (tests/test_layers.py, DEFERRED)

    register_sweeper()   # hydra/sweeper=puma_bench, the default (puma_bench.app.study)
    try:
        _app()
    except KeyboardInterrupt:   # Ctrl-C: the job table of what finished (below), then one line, no traceback
        interrupted = True
    else:
        interrupted = False
    finally:
        # a sweep that Hydra ended early (a job failed: no on_multirun_end) still ends with its job table
        print_pending_table()
    if interrupted:
        where = next((e.split("=", 1)[1].strip("'") for e in extra if e.startswith("hydra.sweep.dir=")), None)
        print("puma_bench: interrupted (Ctrl-C): finished jobs are kept"
              + (f"; resume the rest with the same command and hydra.sweep.dir={where}" if where else ""),
              file=sys.stderr)
        raise SystemExit(130)
    if missing_outputs:   # every job ran, but the sweep's report or merge was not made (said above): not a success
        raise SystemExit(1)


if __name__ == "__main__":
    main()
