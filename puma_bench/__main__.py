"""The experiment app: ``python -m puma_bench [experiment=NAME] [key=value ...]`` (Hydra).

Besides Hydra's own syntax, an integer range ``key=a..b`` (inclusive, as users write it) turns the
call into a multirun over a, a+1, ..., b: ``seed=0..9`` is ``--multirun seed=range(0,10)``.
Configs are validated before Hydra creates any folder: a bad value prints one line naming the key
and the allowed range, and exits with status 2.
"""

from __future__ import annotations

import re
import sys
import traceback
from pathlib import Path

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException
from omegaconf import DictConfig, OmegaConf
from omegaconf.errors import OmegaConfBaseException

from .config import ConfigError
from .paths import conf_dir, to_plain

_RANGE = re.compile(r"^(?P<key>[+~]{0,2}[A-Za-z_][\w./@-]*)=(?P<a>-?\d+)\.\.(?P<b>-?\d+)$")
_RANGEISH = re.compile(r"^(?P<key>[+~]{0,2}[A-Za-z_][\w./@-]*)=(?P<value>-?\d*\.\.-?\d*)$")
_NO_VALIDATION = {"--help", "-h", "--hydra-help", "--cfg", "-c", "--info", "-i", "--shell-completion", "-sc",
                  "--version", "--config-path", "-cp", "--config-name", "-cn", "--config-dir", "-cd"}
_MULTIRUN = {"-m", "--multirun"}


class UsageError(ValueError):
    pass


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


def _configs_to_check(overrides: list[str]):
    """The configs the call would run, every combination of the swept values (Hydra's and the
    experiment's own ``hydra.sweeper.params``), Hydra's parser expanding each sweep. Hydra composes
    once per combination of swept config *groups* (``operators=a,b``); the swept values of plain
    keys (``pop_size=20..400``) are set on a copy of that config, so a long sweep costs no composes."""
    import itertools

    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser

    parser = OverridesParser.create()
    parsed = parser.parse_overrides(overrides)
    fixed = [o.input_line for o in parsed if not o.is_sweep_override()]
    sweeps = {o.get_key_element(): list(o.sweep_string_iterator()) for o in parsed if o.is_sweep_override()}
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        base = fixed + [f"{k}={v[0]}" for k, v in sweeps.items()]
        cfg = compose("config", overrides=base, return_hydra_config=True)
        params = cfg.hydra.sweeper.get("params") or {}
        yield cfg
        for key, value in params.items():
            if key not in sweeps:
                sweeps[key] = list(parser.parse_overrides([f"{key}={value}"])[0].sweep_string_iterator())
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
            composed = compose("config", overrides=fixed + [f"{k}={v}" for k, v in zip(groups, gcombo)]
                               + [f"{k}={v[0]}" for k, v in plain.items()] + [f"seed={s}" for s in seeds[:1]])
            for combo in itertools.product(*plain.values()):
                yield with_values(composed, plain, combo)
            if i == 0:
                for seed in seeds[1:]:
                    yield with_values(composed, ["seed"], [seed])


def _is_group(key: str) -> bool:
    """A config group of the app (``operators``, ``robot``, ``experiment``, ...), or one of Hydra's."""
    key = key.lstrip("+~").split("@")[0]
    return (conf_dir() / key).is_dir() or key.startswith("hydra/")


def check_overrides(overrides: list[str]) -> bool:
    """Validate every config the call would run; True if the experiment sweeps by itself
    (``hydra.sweeper.params``), i.e. the call is a multirun even without ``-m``."""
    from .config import validate

    sweeps_itself, arms = False, {}
    for cfg in _configs_to_check(overrides):
        plain = OmegaConf.to_container(cfg, resolve=False)
        hydra_cfg = plain.pop("hydra", None)
        if hydra_cfg is not None:
            sweeps_itself = bool((hydra_cfg.get("sweeper") or {}).get("params"))
            arms = (hydra_cfg.get("sweeper") or {}).get("arms") or {}
        validate(to_plain(OmegaConf.create(plain)))
    if arms:   # the study sweeper (puma_bench.study): every arm's configs too
        from .study import arm_overrides

        for arm in (a for a in arms.values() if a):
            for cfg in _configs_to_check(arm_overrides(arm, overrides)):
                plain = OmegaConf.to_container(cfg, resolve=False)
                plain.pop("hydra", None)
                validate(to_plain(OmegaConf.create(plain)))
    return sweeps_itself


def _task(cfg: DictConfig) -> float | None:
    from . import results
    from .run import execute

    hc = HydraConfig.get()
    run_dir = Path(hc.runtime.output_dir)
    plain = to_plain(cfg)
    digest = results.config_digest(plain)
    done = results.read_summary(run_dir)
    if done is not None and done.get("config_digest") == digest:
        print(f"skipping {run_dir}: complete (summary.json present, same config, final HV {done['final_hv']:.4f})")
        return done["final_hv"]
    if done is not None:
        print(f"recomputing {run_dir}: its summary.json was made with a different config")
    if plain["evaluator"] == "numba":
        from . import kernel

        parallel = int(plain["num_threads"]) > 1
        if not kernel.is_compiled_cached(parallel=parallel):
            print("compiling the simulation kernel (first run only) ...", flush=True)
            print(f"compiled in {kernel.warmup(parallel=parallel):.1f} s", flush=True)
    trackers = []
    if plain["tracking"].get("enabled", False):
        from .tracking.rerun_tracker import RerunTracker

        trackers.append(RerunTracker(plain["tracking"]))
    command = " ".join(["python -m puma_bench", *hc.overrides.task])
    try:
        summary = execute(plain, run_dir, trackers=trackers, config_yaml=OmegaConf.to_yaml(cfg), command=command,
                          extra={"config_digest": digest})
    except BaseException as err:
        results.write_json({"type": type(err).__name__, "message": str(err),
                            "traceback": traceback.format_exc()}, run_dir / results.ERROR)
        raise
    extra = ""
    if plain["experiment_name"] == "paper":
        extra = "  (the paper, MATLAB R2012a: 0.3341 s)"
    print(f"done: final HV {summary['final_hv']:.4f}, archive HV {summary['final_archive_hv']:.4f}, "
          f"elapsed time {summary['wall_time']:.4f} s{extra}; results in {run_dir}")
    return summary["final_hv"]


_app = hydra.main(version_base="1.3", config_path=str(conf_dir()), config_name="config")(_task)


def main(argv: list[str] | None = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    try:
        inspect_only = bool(_NO_VALIDATION & set(args))
        args = rewrite_ranges(args, multirun=not inspect_only)
        if not inspect_only:
            if check_overrides([a for a in args if not a.startswith("-")]) and not _MULTIRUN & set(args):
                args.insert(0, "--multirun")  # e.g. experiment=compare sweeps both operator families
    except (UsageError, ConfigError, HydraException, OmegaConfBaseException) as err:
        # ours name the key; Hydra's name the unknown group option / key or the parse error
        print(f"puma_bench: error: {' '.join(str(err).split())}", file=sys.stderr)
        raise SystemExit(2) from None
    if not inspect_only:
        from .tracking.rerun_tracker import disable_analytics

        disable_analytics()   # rerun 0.41 reads ~/.config/rerun/analytics.json; only once the call is valid
    if _MULTIRUN & set(args):  # argparse takes no flag between overrides: put it first
        args = ["--multirun"] + [a for a in args if a not in _MULTIRUN]
    sys.argv = [sys.argv[0]] + args
    from .study import register_sweeper

    register_sweeper()   # hydra/sweeper=study (experiment=study)
    _app()


if __name__ == "__main__":
    main()
