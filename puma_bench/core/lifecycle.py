"""A worker process dies with the process that started the call (no orphans after ``kill -9``).

joblib's loky workers outlive a parent killed by SIGKILL (nothing tells them), and so do their
resource trackers while a worker holds their pipe. :func:`die_with_parent` arms, in a worker only,
a watchdog thread that exits the worker when its parent changes (a dead parent's children are
re-parented at once, even while the parent is an unreaped zombie) or the app's main process is gone.
Not the kernel's PR_SET_PDEATHSIG: it fires when the spawning *thread* ends, which loky's manager
thread may do while the sweep goes on.
"""

from __future__ import annotations

import os
import sys
import threading
import time

#: pid of the process that ran ``python -m puma_bench`` (inherited by every worker it spawns)
ENV = "PUMA_BENCH_PARENT_PID"
_armed = False


def mark_parent() -> None:
    """Called once by the app's main process, before any worker exists. An inherited value is kept only when
    it names a live ancestor of this process (the app run inside an app's worker dies with the outer app);
    a stale or malformed one (a copied environment, a dead pid) is replaced, else every worker would exit."""
    inherited = os.environ.get(ENV, "")
    if not (inherited.isdigit() and int(inherited) in _ancestors()):
        os.environ[ENV] = str(os.getpid())


def _ancestors() -> set[int]:
    """The pids above this process (Linux /proc; empty elsewhere: an inherited value is then replaced)."""
    out, pid = set(), os.getppid()
    while pid > 1 and pid not in out:
        out.add(pid)
        try:
            with open(f"/proc/{pid}/stat") as fh:
                pid = int(fh.read().rsplit(")", 1)[1].split()[1])   # the field after the state: ppid
        except (OSError, ValueError, IndexError):
            break
    return out


def _parent_gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


def watch_parent(ppid: int, root_pid: int | None = None, poll: float = 0.5) -> None:
    """Exit this process (code 70) when its parent is no longer ``ppid`` (it died: the child was
    re-parented) or ``root_pid`` is gone; a daemon thread polls every ``poll`` s. For the pool
    initializers of worker processes (the app's launcher, the report's figure workers)."""
    def watch() -> None:
        while True:
            time.sleep(poll)
            if os.getppid() != ppid or (root_pid is not None and _parent_gone(root_pid)):
                os._exit(70)   # nothing left to report to; exit at once, without joining threads

    threading.Thread(target=watch, name="puma_bench-parent-watch", daemon=True).start()


def die_with_parent(poll: float = 0.5) -> bool:
    """In a worker (a process other than the app's main one): exit when the main process dies.
    Returns True if armed (idempotent; a no-op in the main process, where nohup must keep working)."""
    global _armed
    root = os.environ.get(ENV)
    if _armed or root is None or int(root) == os.getpid():
        return False
    watch_parent(os.getppid(), int(root), poll)
    _armed = True
    return True


def fork_blocker() -> str | None:
    """Why this process must not fork workers now, or None if it may: not Linux (fork is unsafe on
    macOS, absent on Windows), another Python thread (whose locks a child could inherit held), or
    numba's threading layer running (GNU OpenMP, for one, kills a forked child that uses it). The
    app's launcher and the report's figure workers fork only when this is None."""
    if not sys.platform.startswith("linux"):
        return f"fork is not safe on {sys.platform}"
    if threading.active_count() > 1:
        return f"{threading.active_count() - 1} other thread(s) run in this process"
    if getattr(sys.modules.get("numba.np.ufunc.parallel"), "_is_initialized", False):
        return "numba's threading layer runs in this process"
    return None


def fork_is_safe() -> bool:
    """:func:`fork_blocker` is None."""
    return fork_blocker() is None
