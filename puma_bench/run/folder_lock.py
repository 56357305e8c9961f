"""The OS lock of an output folder: one writer at a time, whoever writes (the app's runs and sweeps, the
recorder of an optimiser outside the suite). :class:`FolderLock` is an ``fcntl.flock`` on
``<folder>/.puma_bench.lock``, released by the kernel when the holder exits, even by ``kill -9``; the file
holds the holder's pid and host."""

from __future__ import annotations

import os
import socket
from pathlib import Path

from puma_bench.core.settings import ConfigError

LOCK = ".puma_bench.lock"


class FolderError(ConfigError):
    """A folder the call may not write into; the message is one line naming it."""


class FolderLock:
    """Exclusive, non-blocking OS lock of a folder (see the module doc). ``acquire`` raises FolderError
    naming the holder (pid@host) when another process has it.

    Not ``filelock``: its native Unix lock is the same ``fcntl.flock`` (released by the kernel on SIGKILL
    too), inside a far larger machinery in 4.x (soft markers, leases, hard-link checks); it would add a
    dependency for these 20 lines, which also do one thing of their own: the holder writes its pid and host
    into the file it holds, and a refused process reads them from the descriptor it failed to lock, to name
    the holder in its one-line refusal (checked 2026-12-18 against filelock 4.6.1)."""

    def __init__(self, folder: Path, what: str):
        self.given, self.what = Path(folder), what
        self.folder = self.given.absolute()   # absolute: a job may change its working folder (hydra.job.chdir)
        self.path = self.folder / LOCK
        self._fd: int | None = None

    def acquire(self) -> FolderLock:
        import fcntl

        self.folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.read(fd, 200).decode(errors="replace").strip() or "another process"
            os.close(fd)
            raise FolderError(f"{self.given} is in use by another {self.what} ({holder}); "
                              "wait for it or choose another folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"pid {os.getpid()} on {socket.gethostname()}\n".encode(), 0)
        self._fd = fd
        return self

    @property
    def held(self) -> bool:
        """True between :meth:`acquire` and :meth:`release`."""
        return self._fd is not None

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)   # closing drops the flock; the lock file stays (other holders may open it)
            self._fd = None

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()
