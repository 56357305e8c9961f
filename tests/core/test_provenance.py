"""puma_bench.core.provenance.git_commit: a change to the code marks the commit dirty, a regenerated report does not."""

from __future__ import annotations

import shutil
import subprocess

import pytest

from puma_bench.core.provenance import git_commit

pytestmark = pytest.mark.skipif(shutil.which("git") is None, reason="git is not installed")


def _git(repo, *args):
    subprocess.run(["git", *args], cwd=repo, check=True, capture_output=True,
                   env={"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
                        "GIT_COMMITTER_EMAIL": "t@t", "PATH": "/usr/bin:/bin", "HOME": str(repo)})


def test_only_code_changes_mark_the_commit_dirty(tmp_path):
    for rel in ("puma_bench/run/run.py", "conf/config.yaml", "reports/study.md", "README.md"):
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text("v1\n")
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", "-A")
    _git(tmp_path, "commit", "-qm", "one")
    head = git_commit(tmp_path)
    assert head is not None and len(head) == 40
    (tmp_path / "reports/study.md").write_text("regenerated\n")     # a report rewritten in place
    (tmp_path / "README.md").write_text("edited\n")
    assert git_commit(tmp_path, mark_dirty=True) == head
    (tmp_path / "conf/config.yaml").write_text("v2\n")              # the code itself
    assert git_commit(tmp_path, mark_dirty=True) == head + " (with uncommitted changes)"
