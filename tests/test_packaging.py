"""conf/ is found whether the package is installed editable (the test venv) or as a wheel."""

import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_editable_install_finds_the_checkout_conf():
    from puma_bench.core.paths import conf_dir

    assert conf_dir() == ROOT / "conf"


def _packages_in_the_tree() -> set[str]:
    dirs = [p.parent for p in (ROOT / "puma_bench").rglob("__init__.py")]
    dirs += [p.parent for p in (ROOT / "hydra_plugins").rglob("__init__.py")]
    return {".".join(d.relative_to(ROOT).parts) for d in dirs} | {"puma_bench.conf"}


def test_pyproject_lists_every_package():
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    assert listed == _packages_in_the_tree()


def test_wheel_ships_conf_and_the_app_runs_from_it(tmp_path):
    pytest.importorskip("setuptools")
    # build from a copy of the tracked sources, so that no build/ folder is left in the checkout
    src = tmp_path / "src"
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    for rel in files:
        (src / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / rel, src / rel)
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation", str(src),
                    "-w", str(wheels)], check=True, capture_output=True, timeout=300)
    (wheel,) = wheels.glob("puma_bench-*.whl")
    shipped = set(zipfile.ZipFile(wheel).namelist())
    tracked = {rel for rel in files if rel.endswith(".py") and rel.startswith(("puma_bench/", "hydra_plugins/"))}
    assert tracked <= shipped, sorted(tracked - shipped)
    assert {f"puma_bench/conf/{rel.removeprefix('conf/')}" for rel in files
            if rel.startswith("conf/") and rel.endswith(".yaml")} <= shipped
    site = tmp_path / "site"
    subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(wheel)],
                   check=True, capture_output=True, timeout=300)
    env = {"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"}
    probe = subprocess.run(
        [sys.executable, "-c", "import puma_bench.core.paths as p; print(p.__file__); print(p.conf_dir())"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        check=True,
    )
    module_file, conf = probe.stdout.split()
    assert module_file.startswith(str(site)) and conf.startswith(str(site))
    proc = subprocess.run([sys.executable, "-m", "puma_bench", "experiment=paper", "--cfg", "job"],
                          capture_output=True, text=True, cwd=tmp_path, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "experiment_name: paper" in proc.stdout and "name: paper" in proc.stdout
