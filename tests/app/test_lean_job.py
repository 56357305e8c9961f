"""puma_bench.app.lean_job.run_job does what Hydra's run_job does: the same .hydra/ files byte for byte, the same
HydraConfig, working directory, environment and callbacks while the task runs, the same JobReturn, and the same
state after it (also when the task raises, and with hydra.job.chdir=true)."""

from __future__ import annotations

import os
import shutil

import pytest
from hydra._internal.callbacks import Callbacks
from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra._internal.utils import create_config_search_path
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from hydra.core.utils import JobStatus, setup_globals
from hydra.core.utils import run_job as hydra_run_job
from hydra.types import HydraContext, RunMode
from omegaconf import OmegaConf, open_dict

from puma_bench.app import lean_job
from puma_bench.core.paths import conf_dir

SEEN: list[dict] = []


class Probe:
    """A Hydra callback that notes what it is called with (hydra.callbacks.probe below)."""

    def on_job_start(self, config, **kwargs) -> None:
        SEEN.append({"start": (config.hydra.job.num, config.hydra.runtime.output_dir, sorted(kwargs))})

    def on_job_end(self, config, job_return, **kwargs) -> None:
        SEEN.append({"end": (config.hydra.job.num, job_return.status, job_return.task_name, sorted(kwargs))})


def _task(cfg):
    hc = HydraConfig.get()
    SEEN.append({"task": (hc.job.num, hc.runtime.output_dir, hc.job.override_dirname, os.getcwd(),
                          os.environ.get("PUMA_BENCH_PROBE"), OmegaConf.to_yaml(cfg), "hydra" in cfg)})
    if cfg.seed == 13:
        raise RuntimeError("seed 13 fails")
    return cfg.seed * 10


@pytest.fixture
def context():
    setup_globals()
    loader = ConfigLoaderImpl(config_search_path=create_config_search_path(str(conf_dir())))
    yield loader
    GlobalHydra.instance().clear()


def _config(loader, tmp_path, overrides: list[str], idx: int):
    head = [f"hydra.sweep.dir={tmp_path / 'sweep'}", "+hydra.job.env_set.PUMA_BENCH_PROBE=on",
            f"+hydra.callbacks.probe._target_={__name__}.Probe"]
    master = loader.load_configuration("config", ["experiment=study", *head], RunMode.MULTIRUN)
    cfg = loader.load_sweep_config(master, overrides)
    with open_dict(cfg):
        cfg.hydra.job.id = idx
        cfg.hydra.job.num = idx
    return master, cfg


def _one(run, loader, tmp_path, overrides, idx):
    master, cfg = _config(loader, tmp_path, overrides, idx)
    HydraConfig.instance().set_config(master)
    before = (os.getcwd(), HydraConfig.instance().cfg, os.environ.get("PUMA_BENCH_PROBE"))
    SEEN.clear()
    ret = run(hydra_context=HydraContext(config_loader=loader, callbacks=Callbacks(cfg)), task_function=_task,
              config=cfg, job_dir_key="hydra.sweep.dir", job_subdir_key="hydra.sweep.subdir")
    after = (os.getcwd(), HydraConfig.instance().cfg, os.environ.get("PUMA_BENCH_PROBE"))
    assert after[0] == before[0] and after[1] is before[1] and after[2] == before[2] is None
    out = ret.working_dir if ret.working_dir != os.getcwd() else cfg.hydra.runtime.output_dir
    files = {p.name: p.read_bytes() for p in sorted((tmp_path / "sweep").rglob(".hydra/*"))}
    shutil.rmtree(tmp_path / "sweep")          # the next run writes the same folder again
    # a failed job's .return_value raises its exception: its repr is compared
    value = ret.return_value if ret.status == JobStatus.COMPLETED else repr(ret._return_value)
    return {"files": files, "seen": list(SEEN), "out": out, "status": ret.status, "value": value,
            "cfg": OmegaConf.to_yaml(ret.cfg), "hydra_cfg": OmegaConf.to_yaml(ret.hydra_cfg),
            "overrides": ret.overrides, "task_name": ret.task_name, "working_dir": ret.working_dir}


@pytest.mark.parametrize("overrides", [
    ["operators=sbx_pm", "pop_size=16", "n_gen=8", "seed=3"],
    ["operators=realvalued", "pop_size=8", "n_gen=64", "seed=13"],               # the task raises
    ["operators=sbx_pm", "pop_size=8", "n_gen=8", "seed=4", "hydra.job.chdir=true"],
])
def test_lean_run_job_is_hydras_run_job(context, tmp_path, overrides):
    hydra_side = _one(hydra_run_job, context, tmp_path, overrides, 5)
    lean_side = _one(lean_job.run_job, context, tmp_path, overrides, 5)
    assert set(hydra_side["files"]) == {"config.yaml", "hydra.yaml", "overrides.yaml"}
    assert lean_side == hydra_side
    task = next(s["task"] for s in hydra_side["seen"] if "task" in s)
    assert task[0] == 5 and task[4] == "on" and task[6] is False        # HydraConfig, env_set, no hydra node
    assert [next(iter(s)) for s in hydra_side["seen"]] == ["start", "task", "end"]
    if "hydra.job.chdir=true" in overrides:
        assert task[3] == task[1]                                         # the task ran in its folder
    if "seed=13" in overrides:
        assert hydra_side["status"] == JobStatus.FAILED and "seed 13 fails" in hydra_side["value"]
