"""A fresh sweep's ``sweep.rrd`` opened in rerun's web viewer in headless Chromium: the comparison is the
recording that opens, with its own layout, and its series are drawn.

A real Hydra multirun (``experiment=smoke pop_size=8,12 seed=0,1``: two groups of two seeds) writes the
sweep; the SDK's own ``rerun`` binary serves its ``sweep.rrd`` (``--serve-web`` on 127.0.0.1); selenium
drives Debian's ``chromium`` + ``chromium-driver`` (installed by ``.ci/run`` where absent) with every host
name but 127.0.0.1 unresolvable. From the page it reads what the viewer shows: the active recording and
the active blueprint, as the viewer's own ``WebHandle`` encodes them (``save_recording`` /
``save_blueprint``, read back here with ``rerun.chunk.RrdReader``), and a screenshot, in which the two
groups' colours must appear. The software rasteriser needs 30-90 s to draw; the test polls for up to
``PUMA_BENCH_BROWSER_WAIT`` s (default 240). Skipped, saying why, where Chromium, its driver or selenium
is missing.
"""

from __future__ import annotations

import base64
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

from puma_bench.testing.servers import stop, wait_for_port
from puma_bench.tracking.merge import rerun_cli
from puma_bench.tracking.rerun_draw import joint_color
from puma_bench.tracking.rerun_setup import disable_analytics

RrdReader = pytest.importorskip("rerun.chunk").RrdReader

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
WAIT = float(os.environ.get("PUMA_BENCH_BROWSER_WAIT", "240"))

pytestmark = pytest.mark.skipif(
    CHROMIUM is None or DRIVER is None,
    reason="no Chromium / chromedriver (Debian: apt-get install chromium chromium-driver; .ci/run does it as root)",
)

# the page's WebHandle encodes the active recording / blueprint as .rrd bytes: base64 across the driver
READ_STORE = """
try { const b = window._handle.save_%s(); let s = '';
      for (let i = 0; i < b.length; i += 8192) s += String.fromCharCode.apply(null, b.subarray(i, i + 8192));
      return btoa(s); } catch (e) { return null; }
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("browser_sweep")
    proc = subprocess.run([sys.executable, "-m", "puma_bench", "experiment=smoke", "pop_size=8,12", "seed=0,1",
                           f"output_root={root}"], capture_output=True, text=True, cwd=root, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (folder,) = (root / "smoke").iterdir()
    assert (folder / "sweep.rrd").is_file()
    return folder


@pytest.fixture(scope="module")
def page(sweep, tmp_path_factory):
    """The web viewer on ``sweep.rrd`` in headless Chromium: (driver, seconds until the comparison was drawn)."""
    webdriver = pytest.importorskip("selenium.webdriver", reason="selenium is in the test extra")
    from selenium.webdriver.chrome.service import Service

    disable_analytics()
    web, grpc = free_port(), free_port()
    server = subprocess.Popen([str(rerun_cli()), "--serve-web", "--bind", "127.0.0.1", "--web-viewer-port", str(web),
                               "--port", str(grpc), str(sweep / "sweep.rrd")],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    opts = webdriver.ChromeOptions()
    for arg in ("--headless=new", "--use-gl=swiftshader", "--enable-unsafe-swiftshader", "--no-sandbox",
                "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
                "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1", "--window-size=1600,1000",
                "--user-data-dir=" + tempfile.mkdtemp(prefix="puma_bench_chromium_")):
        opts.add_argument(arg)
    opts.binary_location = CHROMIUM
    driver = None
    try:
        wait_for_port(web)
        driver = webdriver.Chrome(service=Service(DRIVER), options=opts)
        t0 = time.monotonic()
        driver.get(f"http://127.0.0.1:{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy")
        yield driver, t0
    finally:
        if driver is not None:
            driver.quit()
        stop(server)


def read_store(driver, kind: str, out: Path) -> RrdReader | None:
    data = driver.execute_script(READ_STORE % kind)
    if not data:
        return None
    out.write_bytes(base64.b64decode(data))
    return RrdReader(out)


def color_pixels(png: Path, color: list[int], tol: float = 12.0) -> int:
    """How many pixels of the screenshot's views are within ``tol`` (per channel) of ``color`` (the left
    panel and the top bar left out: they hold the viewer's own blue and orange)."""
    from matplotlib.image import imread

    img = np.asarray(imread(png), dtype=float)[..., :3] * 255.0
    h, w = img.shape[:2]
    img = img[int(0.08 * h):, int(0.16 * w):]
    return int(np.sum(np.all(np.abs(img - np.asarray(color, dtype=float)) <= tol, axis=-1)))


def view_names(reader: RrdReader) -> set[str]:
    names = set()
    for store in reader.blueprints():
        for chunk in reader.stream(store=store).to_chunks():
            for key, values in chunk.to_record_batch().to_pydict().items():
                if key.endswith(":display_name"):
                    names |= {v[0] if isinstance(v, list) else v for v in values if v}
    return names


def test_sweep_rrd_opens_on_the_comparison_drawn_as_a_comparison(sweep, page, tmp_path):
    driver, t0 = page
    comparison_id = str(uuid.uuid5(uuid.NAMESPACE_URL, f"puma_bench-sweep|{sweep.resolve()}"))
    png = tmp_path / "viewer.png"
    recording = blueprint = None
    drawn = {}
    while time.monotonic() - t0 < WAIT:
        time.sleep(5)
        recording = read_store(driver, "recording", tmp_path / "active.rrd")
        # still loading (or on the welcome screen): no store yet, or one whose store info has not arrived (the
        # CI of 2026-12-22 read such an empty one at 17 s, with the series already on screen)
        if recording is None or not recording.recordings():
            continue
        blueprint = read_store(driver, "blueprint", tmp_path / "blueprint.rrd")
        driver.save_screenshot(str(png))
        # the two groups' mean lines (pop_size=8: colour 0, pop_size=12: colour 1) on screen
        drawn = {k: color_pixels(png, joint_color(k)) for k in (0, 1)}
        if min(drawn.values()) > 150:
            break
    elapsed = time.monotonic() - t0
    print(f"\nthe viewer drew the comparison after {elapsed:.0f} s; group pixels {drawn}")
    assert recording is not None and recording.recordings(), f"no active recording after {elapsed:.0f} s"
    # the recording that opens is the comparison (the last one merged), not a run
    (active,) = recording.recordings()
    assert (active.application_id, active.recording_id) == ("puma_bench_sweep", comparison_id)
    entities = {c.entity_path for c in recording.stream().to_chunks()}
    assert {"/groups/archive_hv/g0/mean", "/groups/archive_hv/g1/band", "/runs/best_iae_sum/run3"} <= entities
    # ... drawn with its own layout: the blueprint in use is the comparison's, grouped by the swept key
    assert blueprint is not None and {b.application_id for b in blueprint.blueprints()} == {"puma_bench_sweep"}
    names = view_names(blueprint)
    for title in ("archive HV (normalised)", "population HV (normalised)", "best IAE sum over the archive, rad"):
        assert f"{title}: mean and range per group (pop_size)" in names, sorted(names)
        assert f"{title}: every run, coloured by group" in names
    # ... and its series are on screen: both groups' colours, well beyond antialiasing specks
    assert min(drawn.values()) > 150, f"series not drawn after {elapsed:.0f} s: {drawn} ({png})"
