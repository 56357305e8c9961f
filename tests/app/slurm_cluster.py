"""A real single-node Slurm cluster for the tests, started and stopped by the test itself.

Debian's ``slurm-wlm`` and ``munge`` (``.ci/run`` installs them). The cluster lives in a temporary
folder: its own ``slurm.conf`` (found by every Slurm client through ``SLURM_CONF``), state, spool,
logs and free TCP ports, so it never touches a cluster the machine may already belong to. The node
is this host (its real host name, as ``slurmd`` insists) with ``CPUs=2``; one partition ``debug``.
No cgroups (``proctrack/linuxproc``, ``task/none``), no accounting database (``sacct`` then says
"accounting storage is disabled"; submitit falls back to its result files). ``munged`` is started
as user ``munge`` on the system key only if no munge daemon answers already, and stopped again.

``slurmd`` must run as root (it starts jobs as their user): :func:`why_not` gives the reason the
cluster cannot be started here, or None.
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

DAEMONS = ("slurmctld", "slurmd", "munged", "sbatch", "squeue", "scancel", "sinfo", "munge", "unmunge")
MUNGE_KEY = Path("/etc/munge/munge.key")


def _which(name: str) -> str | None:
    return shutil.which(name) or next(
        (str(p) for d in ("/usr/sbin", "/sbin") if (p := Path(d) / name).is_file()), None)


def why_not() -> str | None:
    """Why a single-node Slurm cannot be started on this machine (None: it can)."""
    missing = [d for d in DAEMONS if _which(d) is None]
    if missing:
        return (f"Slurm/munge not installed (missing {', '.join(missing)}); "
                "Debian: apt-get install slurm-wlm munge (.ci/run does it)")
    if os.geteuid() != 0:
        return "slurmd must run as root to start jobs; run the tests as root (as .ci/run does in CI)"
    if not MUNGE_KEY.is_file():
        return f"no munge key at {MUNGE_KEY} (the munge package creates it)"
    return None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _munge_ok() -> bool:
    try:
        cred = subprocess.run([_which("munge"), "-n"], capture_output=True, timeout=10)
        if cred.returncode != 0:
            return False
        return subprocess.run([_which("unmunge")], input=cred.stdout, capture_output=True, timeout=10).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def slurm_conf(root: Path, host: str, *, cpus: int = 2, kill_wait: int = 5) -> str:
    """The cluster's ``slurm.conf`` (all paths under ``root``). ``kill_wait``: s between scancel's
    SIGTERM and its SIGKILL (Slurm's default is 30)."""
    return f"""\
ClusterName=pumatest
SlurmctldHost={host}(127.0.0.1)
SlurmctldPort={_free_port()}
SlurmdPort={_free_port()}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation={root}/state
SlurmdSpoolDir={root}/spool/%n
SlurmctldPidFile={root}/slurmctld.pid
SlurmdPidFile={root}/slurmd.pid
SlurmctldLogFile={root}/slurmctld.log
SlurmdLogFile={root}/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MpiDefault=none
ReturnToService=2
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
KillWait={kill_wait}
MinJobAge=300
SlurmctldTimeout=30
SlurmdTimeout=30
InactiveLimit=0
NodeName={host} NodeHostname={host} CPUs={cpus} State=UNKNOWN
PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP
"""


@contextmanager
def single_node_slurm(root: Path, *, timeout: float = 90.0, kill_wait: int = 5):
    """Start munge (if needed), slurmctld and slurmd in ``root``; yield the environment for Slurm
    clients (``SLURM_CONF`` set); stop every daemon this started (by its pid file) on exit."""
    reason = why_not()
    if reason:
        raise RuntimeError(reason)
    root = Path(root)
    host = socket.gethostname().split(".")[0]
    for sub in ("state", "spool"):
        (root / sub).mkdir(parents=True, exist_ok=True)
    conf = root / "slurm.conf"
    conf.write_text(slurm_conf(root, host, kill_wait=kill_wait))
    env = {**os.environ, "SLURM_CONF": str(conf)}
    started: list[Path] = []
    made: list[Path] = []
    try:
        if not _munge_ok():
            # munged runs as user munge and refuses folders it cannot own: its own folder in /tmp
            # (pytest's tmp folders are root-only)
            mdir = Path(tempfile.mkdtemp(prefix="puma_bench_munge_"))
            made.append(mdir)
            shutil.chown(mdir, "munge", "munge")
            run_dir = Path("/run/munge")  # the clients' default socket folder
            run_dir.mkdir(parents=True, exist_ok=True)
            shutil.chown(run_dir, "munge", "munge")
            proc = subprocess.run(["runuser", "-u", "munge", "--", _which("munged"), f"--pid-file={mdir}/munged.pid",
                                   f"--log-file={mdir}/munged.log", f"--seed-file={mdir}/munged.seed"],
                                  capture_output=True, text=True, timeout=30)
            if proc.returncode != 0:
                raise RuntimeError(f"munged failed to start: {proc.stderr.strip()}")
            started.append(mdir / "munged.pid")
            deadline = time.monotonic() + 20
            while not _munge_ok():
                if time.monotonic() > deadline:
                    raise RuntimeError("munged did not answer within 20 s")
                time.sleep(0.2)
        for daemon, pid in (("slurmctld", "slurmctld.pid"), ("slurmd", "slurmd.pid")):
            subprocess.run([_which(daemon), "-f", str(conf)], env=env, check=True, capture_output=True, timeout=30)
            started.append(root / pid)
        deadline = time.monotonic() + timeout
        while True:
            out = subprocess.run([_which("sinfo"), "-h", "-N", "-o", "%t"], env=env, capture_output=True, text=True)
            if out.returncode == 0 and out.stdout.strip() in ("idle", "mix", "alloc"):
                break
            if time.monotonic() > deadline:
                logs = "\n".join((root / f).read_text()[-1500:] for f in ("slurmctld.log", "slurmd.log")
                                 if (root / f).is_file())
                raise RuntimeError(f"the node did not come up in {timeout:.0f} s (sinfo: {out.stdout.strip()!r} "
                                   f"{out.stderr.strip()!r})\n{logs}")
            time.sleep(0.5)
        yield env
    finally:
        for pid_file in reversed(started):
            _stop(pid_file)
        for folder in made:
            shutil.rmtree(folder, ignore_errors=True)


def _stop(pid_file: Path, grace: float = 15.0) -> None:
    """SIGTERM the daemon whose pid is in ``pid_file`` (one we started), SIGKILL after ``grace`` s."""
    try:
        pid = int(pid_file.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return
    try:
        os.kill(pid, 15)
    except ProcessLookupError:
        return
    deadline = time.monotonic() + grace
    while time.monotonic() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.2)
    try:
        os.kill(pid, 9)
    except ProcessLookupError:
        pass
