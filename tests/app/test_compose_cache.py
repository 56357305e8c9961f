"""puma_bench.app.compose_cache: every derived sweep config equals Hydra's own compose of that job."""

from __future__ import annotations

import pytest
from hydra._internal.config_loader_impl import ConfigLoaderImpl
from hydra._internal.utils import create_config_search_path
from hydra.core.global_hydra import GlobalHydra
from hydra.core.utils import setup_globals
from hydra.types import RunMode
from omegaconf import OmegaConf

from puma_bench.app.compose_cache import ComposeOnceLoader
from puma_bench.core.paths import conf_dir

JOBS = [
    ["operators=realvalued", "pop_size=20", "n_gen=25", "seed=0"],
    ["operators=realvalued", "pop_size=20", "n_gen=25", "seed=1"],          # derived from the first
    ["operators=realvalued", "pop_size=200", "n_gen=50", "seed=7"],         # derived: three plain values
    ["operators=sbx_pm", "pop_size=20", "n_gen=25", "seed=1"],              # another group choice: composed
    ["operators=sbx_pm", "pop_size=50", "n_gen=100", "seed=2"],
    ["backend=random", "algorithm=random", "pop_size=20", "n_gen=25", "seed=3"],
    ["backend=random", "algorithm=random", "pop_size=100", "n_gen=200", "seed=4"],
    ["operators=sbx_pm", "robot=ur5", "pop_size=40", "n_gen=50", "seed=5"],
    ["operators=sbx_pm", "robot=ur5", "pop_size=40", "n_gen=50", "seed=6"],
    ["operators=sbx_pm", "robot=ur5", "pop_size=40", "n_gen=50", "seed=6", "scenario.dt=0.005"],  # not plain
]


@pytest.fixture(params=["experiment=study", "experiment=realvalued"])
def loaders(request):
    setup_globals()
    path = create_config_search_path(str(conf_dir()))
    hydra_loader, cached = ConfigLoaderImpl(config_search_path=path), ComposeOnceLoader(config_search_path=path)
    ComposeOnceLoader._templates.clear()
    master = hydra_loader.load_configuration("config", [request.param], RunMode.MULTIRUN)
    yield hydra_loader, cached, master, request.param
    ComposeOnceLoader._templates.clear()
    GlobalHydra.instance().clear()


def test_derived_configs_equal_hydra_composes(loaders):
    hydra_loader, cached, master, experiment = loaders
    for job in ([experiment] + j for j in JOBS):   # as Hydra's sweeper lists a job: every task override
        want = hydra_loader.load_sweep_config(master, list(job))
        got = cached.load_sweep_config(master, list(job))
        assert got.experiment_name == experiment.split("=")[1]
        a, b = OmegaConf.to_container(want, resolve=False), OmegaConf.to_container(got, resolve=False)
        assert a == b, job
        assert (got.seed, got.pop_size, got.n_gen) == tuple(
            int(next(o for o in job if o.startswith(k + "=")).split("=")[1]) for k in ("seed", "pop_size", "n_gen"))
        assert got.hydra.job.override_dirname == want.hydra.job.override_dirname
        assert OmegaConf.to_yaml(got, resolve=False) == OmegaConf.to_yaml(want, resolve=False)
    # 10 jobs, 5 composed: realvalued, sbx_pm, random search, sbx_pm on the UR5, the same with a dt
    assert len(ComposeOnceLoader._templates) == 5


def test_a_key_given_twice_or_a_non_plain_value_is_composed(loaders):
    hydra_loader, cached, master, _ = loaders
    for job in (
        ["seed=1", "seed=2"],
        ["+extra_key=3", "seed=1"],
        ["pop_size=20", "n_gen=1"],
        ["pop_size=20", "n_gen=2"],
    ):
        want = hydra_loader.load_sweep_config(master, list(job))
        got = cached.load_sweep_config(master, list(job))
        assert OmegaConf.to_container(want, resolve=False) == OmegaConf.to_container(got, resolve=False), job


def test_every_sweep_runs_on_the_app_sweeper():
    # the default of conf/config.yaml, so that `seed=0..9` as typed composes once, not ten times;
    # the study's experiment only adds its arms to the same sweeper
    setup_globals()
    loader = ConfigLoaderImpl(config_search_path=create_config_search_path(str(conf_dir())))
    try:
        for overrides in ([], ["experiment=realvalued"], ["experiment=compare"], ["experiment=study"]):
            cfg = loader.load_configuration("config", overrides, RunMode.MULTIRUN)
            assert cfg.hydra.sweeper._target_ == "hydra_plugins.puma_bench_study.StudySweeper", overrides
            assert bool(cfg.hydra.sweeper.arms) == (overrides == ["experiment=study"])
    finally:
        GlobalHydra.instance().clear()
