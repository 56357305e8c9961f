"""``tracking.live``: a run streamed to a viewer as it runs, through rerun's own sinks, while run.rrd is
written as before and the run's results stay the same bits.

The viewer side is the SDK's own ``rerun`` binary as a gRPC server that saves what it receives
(``rerun --port P --save received.rrd``); real single runs of the app (``experiment=smoke``) connect to
it; both files are read back with ``rerun.chunk.RrdReader``.
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
import warnings
from pathlib import Path

import pandas as pd
import pytest

from puma_bench.testing.servers import stop, wait_for_port
from puma_bench.tracking.base import RunMeta
from puma_bench.tracking.merge import rerun_cli
from puma_bench.tracking.rerun_setup import disable_analytics
from puma_bench.tracking.rerun_tracker import RerunTracker

RrdReader = pytest.importorskip("rerun.chunk").RrdReader


def meta(run_dir: Path) -> RunMeta:
    return RunMeta(run_dir=run_dir, experiment="unit", algorithm="nsga2", operators="sbx_pm", backend="pymoo", seed=1,
                   scenario="realistic", robot="puma560", pop_size=4, n_gen=1, config_yaml="seed: 1\n",
                   variable_names=[f"k{j}" for j in range(12)], objective_names=[f"iae{j}" for j in range(1, 7)])


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def run_app(root: Path, *overrides: str) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run([sys.executable, "-m", "puma_bench", "experiment=smoke", "seed=3", f"output_root={root}",
                           *overrides], capture_output=True, text=True, cwd=root, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (run_dir,) = (root / "smoke").iterdir()
    return run_dir


def hv_rows(path: Path) -> list[tuple[int, int, float]]:
    with warnings.catch_warnings():   # a file the server saved as it went may have no footer: scanned
        warnings.simplefilter("ignore")
        chunks = RrdReader(path).stream().filter(content="/progress/archive_hv", is_static=False).to_chunks()
    rows = []
    for chunk in chunks:
        d = chunk.to_record_batch().to_pydict()
        rows += [(g, e, v[0]) for g, e, v in zip(d["generation"], d["evaluations"], d["Scalars:scalars"])]
    return sorted(rows)


def recordings(path: Path) -> set[tuple[str, str]]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return {(r.application_id, r.recording_id) for r in RrdReader(path).recordings()}


def test_connect_streams_the_run_to_a_grpc_server(tmp_path):
    disable_analytics()
    port = free_port()
    received = tmp_path / "received.rrd"
    server = subprocess.Popen([str(rerun_cli()), "--port", str(port), "--save", str(received)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        wait_for_port(port)
        live = run_app(tmp_path / "live", "tracking.live=connect", f"tracking.url=rerun+http://127.0.0.1:{port}/proxy")
        for _ in range(100):   # the server writes what it received as it goes
            if received.is_file() and hv_rows(received):
                break
            time.sleep(0.1)
    finally:
        stop(server)
    plain = run_app(tmp_path / "plain")
    # the server got the run's recording: same ids, and every generation's archive HV as run.rrd holds it
    rec = recordings(live / "run.rrd")
    assert len(rec) == 1 and rec <= recordings(received)
    assert rec == {("puma_bench_run", next(iter(rec))[1])}
    rows = hv_rows(live / "run.rrd")
    assert [r[0] for r in rows] == [0, 1, 2, 3] and hv_rows(received) == rows
    # ... and run.rrd and the run's results are what they are without the live view
    assert hv_rows(plain / "run.rrd") == rows
    summaries = [json.loads((d / "summary.json").read_text()) for d in (live, plain)]
    for name in ("archive.parquet", "population.parquet"):
        assert summaries[0]["files"][name]["sha256"] == summaries[1]["files"][name]["sha256"], name
    # the history's timings differ from run to run, the rest may not
    timings = ["wall_time", "eval_time"]
    pd.testing.assert_frame_equal(*(pd.read_parquet(d / "history.parquet").drop(columns=timings)
                                    for d in (live, plain)))
    assert summaries[0]["final_archive_hv"] == summaries[1]["final_archive_hv"]


def test_serve_hosts_a_server_while_the_run_lasts(tmp_path):
    port = free_port()
    tracker = RerunTracker({"live": "serve", "url": f"rerun+http://127.0.0.1:{port}/proxy"})
    tracker.start(meta(tmp_path))
    try:
        assert tracker.live_url.startswith("rerun+http://127.0.0.1:") and str(port) in tracker.live_url
        with socket.socket() as s:   # a viewer could connect now
            assert s.connect_ex(("127.0.0.1", port)) == 0
    finally:
        tracker.close()
    assert (tmp_path / "run.rrd").is_file() and RerunTracker({}).live_url is None


@pytest.mark.parametrize(("key", "value", "message"), [
    ("live", "off", "tracking.live must be one of false, spawn, connect, serve, got 'off'"),
    ("live", True, "tracking.live must be one of false, spawn, connect, serve, got True"),
    ("url", "", "tracking.url must be null (rerun's default URL) or a non-empty string, got ''"),
])
def test_live_settings_are_refused_in_one_line(key, value, message):
    with pytest.raises(ValueError) as err:
        RerunTracker({key: value})
    assert str(err.value) == message


def test_the_app_refuses_a_live_mode_in_one_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "puma_bench", "experiment=smoke", "tracking.live=off",
                           f"output_root={tmp_path}"], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert proc.returncode != 0 and not (tmp_path / "smoke").exists()
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert lines == ["puma_bench: error: tracking.live must be one of false, spawn, connect, serve, got 'off'"], \
        proc.stderr
