"""A local server a test (or docs/screenshot.py) starts: wait until it listens, stop it whatever happens."""

from __future__ import annotations

import socket
import subprocess
import time


def wait_for_port(port: int, host: str = "127.0.0.1", seconds: float = 10.0) -> bool:
    """True once something listens on ``host:port``, False after ``seconds`` (0.1 s between tries)."""
    deadline = time.monotonic() + seconds
    while True:
        with socket.socket() as s:
            if s.connect_ex((host, port)) == 0:
                return True
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)


def stop(proc: subprocess.Popen, seconds: float = 10.0) -> None:
    """Terminate ``proc``; kill it if it has not exited within ``seconds``."""
    proc.terminate()
    try:
        proc.wait(timeout=seconds)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
