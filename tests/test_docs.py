"""Docs are code: every command and shown output in README.md and docs/*.md is run or checked here.

What is read. The fenced blocks ```` ```bash ````, ```` ```console ````, ```` ```sh ```` and ```` ``` ```` (no info
string) of README.md and docs/*.md, indented ones (inside a list) too. ```` ```python ````, ```` ```text ````,
```` ```toml ```` and ```` ```yaml ```` blocks are not commands (a page's Python example is run by its own test,
e.g. tests/run/test_tuning.py for docs/usage.md and tests/optimise/test_backend_plugin.py for docs/backend.md).

Shown outputs are RUN. In a block, a line ``$ <command>`` and the lines under it (up to the next ``$`` line or
the block's end) are a command and its shown output. Every such command is run, as typed (``python`` is this
interpreter; the package is installed editable, so ``python -m puma_bench`` works from any folder), in document
order, in one fresh temporary working directory per page: what a command writes lands below it (the app's
``experiments/`` is relative to the working directory), and a later command of the same page sees what an
earlier one wrote (the runs listing after the sweep). Its stdout and stderr together must equal the shown
output after :func:`normalise`; a line ``...`` in the shown output stands for any lines (none included), and
the :data:`OPTIONAL` lines may be missing or present on either side. The exit status must be 2 when the shown
output holds a ``puma_bench: error:`` line, 0 otherwise. Numbers other than the :data:`VOLATILE` ones (HV values,
evaluations, archive sizes, job tables) must match exactly: they are the current code's.

Plain command lines are CHECKED. A block without ``$`` lines holds command lines (``#`` comments, ``\\``
continuations, ``&&`` chains). They are too expensive, or need root, a cluster, a GUI or the network, to run
here; each must match one rule of :data:`CHECK_ONLY` (the reason it is not run), and is checked statically
(:func:`check_command`): a ``python -m <module>`` names an importable module and a ``python <script>`` an
existing file; ``python -m puma_bench`` overrides parse (the app's own range rewrite, Hydra's override parser),
name installed back ends and existing config-group options (every swept value), and the first configuration
they make composes and passes the app's validation (what ``--cfg job`` shows, without starting Hydra's app);
the repository paths mentioned exist (outputs below ``experiments/`` and ``<placeholder>`` parts excepted).

Every relative link of the pages (``[text](target)``, images too) must resolve.

Regenerating the shown outputs (after a change of the problem, say) is one command::

    python tests/test_docs.py --update            # every page; or name pages: README.md docs/usage.md

It runs every shown command as the test does and writes its real output into the page, keeping the page's
``...`` lines where they stand: each shown line is matched to an output line of the same shape (digits aside),
and replaced by it. A shown output that no longer has the shape of the real one is replaced whole (a warning
says which; trim it with ``...`` by hand).
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import re
import shlex
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = ["README.md", *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "docs").glob("*.md"))]
COMMAND_LANGS = {"bash", "console", "sh", "shell", ""}
WILDCARD = "..."

#: Shown outputs: each is run (the page order; the working directory shared within a page), with why it is here.
RUN = {
    ("README.md", "python -m puma_bench experiment=smoke tracking=none"):
        "a whole run in seconds: one line per generation and the final line with HV and the results folder",
    ("docs/usage.md", "python -m puma_bench pop_size=1"):
        "a bad value: one line naming the key and the range, exit 2, nothing written",
    ("docs/usage.md", "python -m puma_bench experiment=smoke pop_size=8,12 n_gen=2,3 hydra.sweep.dir=experiments/grid"):
        "a 4-job sweep (job-id prefixes, the slow-step lines, the job table, the merged recording and the report), "
        "then the same call again: the resume that finds every job complete and runs nothing",
    ("docs/usage.md", "python -m puma_bench.runs experiments/grid 'n_gen>2' --sort final_hv --desc"):
        "the runs listing with a comparison filter and a sort, over the sweep just run: the varying keys first",
    ("docs/usage.md", "python -m puma_bench experiment=smoke hydra/sweeper=optuna"):
        "Hydra's Optuna sweeper refused in one line naming what to use instead, exit 2, nothing written",
}

#: Plain command lines: each is checked statically, never run; the first rule (a regex on the logical line)
#: that matches gives the reason. ``overrides=False``: its ``python -m puma_bench`` overrides are not validated
#: (they name a back end that only its own test installs); ``paths=False``: its paths are not checked (the
#: package folder that test builds from the page).
CHECK_ONLY: list[tuple[str, str, dict]] = [
    (r"^python3\.11 -m venv \.venv && \.venv/bin/pip install",
     "the set-up commands themselves: a new venv and a pip install (network, minutes), then a 100 x 100 run "
     "or the whole test suite (30 min)", {}),
    (r"hydra/launcher=puma_bench_slurm",
     "the study on a multi-node Slurm cluster with a shared file system; tests/app/test_slurm.py runs "
     "experiment=study_smoke through this launcher (batches of 20, 6 jobs per task) on a single-node one", {}),
    (r"experiment=study", "the study: 5,986 runs, about 90 minutes on 2 cores", {}),
    (r"^python -m puma_bench\.study \S+ --verify \d+$",
     "re-runs runs of a finished study (experiments/study exists only after it); tests/run/test_verify.py runs "
     "--verify on real sweeps, one made on another CPU target", {}),
    (r"hydra/launcher=submitit_slurm", "needs a Slurm cluster (tests/app/test_slurm.py runs one of its own)", {}),
    (r"^(apt-get install -y slurm|mkdir -p /run/munge|H=|printf |slurmctld)",
     "sets up a one-machine Slurm as root (apt, munge, slurmctld); tests/app/slurm_cluster.py does the same "
     "in a temporary folder", {}),
    (r"^pip install \./pb-randomsearch|backend=randomsearch|^python -m pytest pb-randomsearch/",
     "the plugin example of docs/backend.md: tests/optimise/test_backend_plugin.py builds the package from the "
     "page, installs it and runs these commands and its contract test", {"overrides": False, "paths": False}),
    (r"chromium|/tmp/shotvenv|docs/screenshot\.py",
     "the screenshots: Chromium and selenium from apt and pip, a browser run of minutes (docs/screenshot.md)", {}),
    (r"^\.venv/bin/rerun ", "opens rerun's viewer (a GUI) on a recording", {}),
    (r'^eval "\$\(python -m puma_bench --shell-completion install=bash\)"$',
     "changes the shell's completion: tests/app/test_hydra_idioms.py sources the printed script in bash and "
     "completes `python -m puma_bench` lines with it", {"paths": False}),
    (r"^\.venv/bin/pip install -e '\.\[mlflow\]'$",
     "installs the MLflow extra (the package index, a minute); the test extra holds it too", {}),
    (r"^\.venv/bin/mlflow ui ",
     "starts MLflow's web UI, a server that runs until stopped (tests/tracking/test_mlflow.py reads a store the "
     "app wrote with MLflow's own client)", {"paths": False}),
    (r"^python -m puma_bench\.(runs|report|tracking\.merge)\b",
     "reads the folders of real sweeps (experiments/compare/<date_time>, ...), which exist only after them", {}),
    (r"^python -m puma_bench --help$", "the help: tests/app/test_app.py runs it and checks its content", {}),
    (r"^python -m puma_bench experiment=(smoke|paper)( |$)",
     "a few-second run, left out for this test's budget: the README's smoke run shows the same console", {}),
    (r"^(python -m puma_bench|puma-bench)( |$)",
     "a run or sweep of real size (a 100 x 100 run and up: seconds to minutes each, beyond this test's "
     "budget); the README's smoke run and docs/usage.md's sweep show the same console", {}),
]

#: Volatile parts of an output, replaced before comparing (whitespace runs are then made one space, since
#: a column's width follows its values). Everything else is compared exactly.
VOLATILE = [
    (re.compile(r"\d{4}-\d{2}-\d{2}_\d{2}-\d{2}-\d{2}(?:_\d+)?"), "<date_time>"),   # time-stamped folders
    (re.compile(r"\[\d{4}-\d{2}-\d{2} \d{2}:\d{2}:\d{2},\d{3}\]"), "[<log time>]"),  # Hydra's log lines
    (re.compile(r"\d+\.\d+ s\b"), "<t> s"),           # seconds: per generation, elapsed, a step's time
    (re.compile(r"\b\d+ at a time\b"), "<n> at a time"),   # the launcher's jobs at once: one per core
]
#: In a row of a job table or of the runs listing (it holds a status word) the wall-time column, the one
#: number with exactly one decimal (HV values have four).
TABLE_ROW = re.compile(r"\b(complete|failed|incomplete|corrupt)\b")
TABLE_TIME = re.compile(r"(?<!\S)\d+\.\d(?!\S)")
#: Lines that may or may not be printed: a step's before/after lines appear only when it takes over a second
#: (puma_bench.app.console.slow_step), the kernel's compile lines only on a first run.
OPTIONAL = [re.compile(p) for p in (
    r"^(\[\d+\] )?validating the configs \.\.\.$",
    r"^(\[\d+\] )?configs valid \(<t> s\)$",
    r"^(\[\d+\] )?compiling the simulation kernel \(first run only\) \.\.\.$",
    r"^(\[\d+\] )?compiled in <t> s$",
    r"^writing the report \.\.\.$",
    r"^merging the recordings \.\.\.$",
)]


# ---------------------------------------------------------------------------------------------- reading pages
@dataclass
class Shown:
    """A ``$ command`` and its shown output, with the 0-based line numbers of the output in its page."""
    page: str
    line: int                 # 1-based line of the ``$`` line
    command: str
    output: list[str]
    start: int                # first output line (0-based index in the page)
    end: int                  # one past the last
    indent: str = ""


@dataclass
class Plain:
    page: str
    line: int
    command: str


@dataclass
class Page:
    shown: list[Shown] = field(default_factory=list)
    plain: list[Plain] = field(default_factory=list)


_FENCE = re.compile(r"^(?P<indent>\s*)```(?P<lang>[\w+-]*)\s*$")


def read_page(page: str, text: str | None = None) -> Page:
    lines = (ROOT / page).read_text().splitlines() if text is None else text.splitlines()
    out, i = Page(), 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if not m:
            i += 1
            continue
        indent, lang, first = m["indent"], m["lang"], i + 1
        j = first
        while j < len(lines) and lines[j].strip() != "```":
            j += 1
        body = [ln[len(indent):] if ln.startswith(indent) else ln.lstrip() for ln in lines[first:j]]
        if lang in COMMAND_LANGS:
            if any(ln.startswith("$ ") for ln in body):
                _shown(out, page, body, first, indent)
            else:
                _plain(out, page, body, first)
        i = j + 1
    return out


def _shown(out: Page, page: str, body: list[str], first: int, indent: str) -> None:
    assert body[0].startswith("$ "), f"{page}:{first + 1}: a shown-output block must start with a '$ ' line"
    for k, ln in enumerate(body):
        if ln.startswith("$ "):
            out.shown.append(Shown(page, first + k + 1, ln[2:].strip(), [], first + k + 1, first + k + 1, indent))
        else:
            out.shown[-1].output.append(ln)
            out.shown[-1].end = first + k + 1


def _plain(out: Page, page: str, body: list[str], first: int) -> None:
    k = 0
    while k < len(body):
        start, logical = k, body[k]
        while logical.rstrip().endswith("\\") and k + 1 < len(body):
            k += 1
            logical = logical.rstrip()[:-1].rstrip() + " " + body[k].strip()
        k += 1
        command = strip_comment(logical)
        if command:
            out.plain.append(Plain(page, first + start + 1, command))


def strip_comment(line: str) -> str:
    """The line without its ``# comment`` (a ``#`` that starts a word outside quotes), as the user spelt it."""
    for m in re.finditer(r"(?<!\S)#", line):
        try:
            shlex.split(line[:m.start()])
        except ValueError:    # an open quote: the # is inside it
            continue
        return line[:m.start()].strip()
    return line.strip()


def all_pages() -> dict[str, Page]:
    return {page: read_page(page) for page in PAGES}


# ---------------------------------------------------------------------------------------------- comparing
def normalise(line: str) -> str:
    for pattern, repl in VOLATILE:
        line = pattern.sub(repl, line)
    if TABLE_ROW.search(line):
        line = TABLE_TIME.sub("<t>", line)
    return " ".join(line.split())


def shape(line: str) -> str:
    """A line with its digits masked: two lines of one shape differ only in their numbers (for --update)."""
    return re.sub(r"\d+", "#", normalise(line))


def is_optional(line: str) -> bool:
    n = normalise(line)
    return any(p.match(n) for p in OPTIONAL)


def align(shown: list[str], actual: list[str], same=lambda a, b: normalise(a) == normalise(b)):
    """Match the shown lines to the actual ones: ``...`` takes any run of lines, optional lines may be absent
    on either side. Returns, per shown line, the index of its actual line (None for ``...`` and an absent
    optional line), or None if they do not match."""

    @functools.cache
    def go(i: int, j: int):
        if i == len(shown):
            return () if all(is_optional(a) for a in actual[j:]) else None
        s = shown[i]
        if s.strip() == WILDCARD:
            for k in range(j, len(actual) + 1):
                rest = go(i + 1, k)
                if rest is not None:
                    return (None, *rest)
            return None
        if j < len(actual) and same(s, actual[j]):
            rest = go(i + 1, j + 1)
            if rest is not None:
                return (j, *rest)
        if is_optional(s):
            rest = go(i + 1, j)
            if rest is not None:
                return (None, *rest)
        if j < len(actual) and is_optional(actual[j]):
            return go(i, j + 1)
        return None

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 10 * (len(shown) + len(actual)) + 1000))
    result = go(0, 0)
    return None if result is None else list(result)


def argv(command: str) -> list[str]:
    words = shlex.split(command)
    if words[0] in ("python", "python3", "python3.11"):
        words[0] = sys.executable
    return words


def run_shown(shown: Shown, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(argv(shown.command), cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                          text=True, timeout=600)


def expected_status(shown: Shown) -> int:
    return 2 if any(ln.startswith("puma_bench: error:") for ln in shown.output) else 0


def mismatch(shown: Shown, proc: subprocess.CompletedProcess) -> str | None:
    actual = proc.stdout.splitlines()
    if proc.returncode != expected_status(shown):
        return f"exit status {proc.returncode}, expected {expected_status(shown)}"
    if align(shown.output, actual) is None:
        return "output differs"
    return None


def _report(shown: Shown, proc: subprocess.CompletedProcess, why: str) -> str:
    return (f"{shown.page}:{shown.line}: $ {shown.command}: {why}\n--- shown (normalised)\n"
            + "\n".join(normalise(s) for s in shown.output) + "\n--- actual (normalised)\n"
            + "\n".join(normalise(a) for a in proc.stdout.splitlines())
            + "\n(regenerate: python tests/test_docs.py --update)")


# ---------------------------------------------------------------------------------------------- static checks
def rule_for(command: str) -> tuple[str, dict] | None:
    for pattern, reason, options in CHECK_ONLY:
        if re.search(pattern, command):
            return reason, options
    return None


_PLACEHOLDER = re.compile(r"<[^<>]*>")
_OUTPUTS = ("experiments/", "experiments")   # the app's output root: its sub-folders are made by runs
_SHELL_VARS = re.compile(r"\$\(([^()]*)\)|\$\{?(\w+)\}?")


def _parts(command: str) -> list[list[str]]:
    """The simple commands of a line (split at ``&&``, ``||``, ``;``, ``|``), each as words; shell variables
    and command substitutions become a plain word (nothing here runs a shell)."""
    lex = shlex.shlex(_SHELL_VARS.sub("x", command), posix=True, punctuation_chars="&|;")
    lex.whitespace_split = True
    parts, cur = [], []
    for word in lex:
        if word in ("&&", "||", ";", "|", "&"):
            parts.append(cur)
            cur = []
        else:
            cur.append(word)
    return [p for p in [*parts, cur] if p]


def _program(words: list[str]) -> tuple[str, str | None, list[str]]:
    """('python', module or script, args) for a Python call, else (program, None, args)."""
    prog = words[0]
    while "=" in prog and len(words) > 1 and not prog.startswith("-"):   # VAR=value before the command
        words = words[1:]
        prog = words[0]
    if prog == "puma-bench":
        return "python", "-m puma_bench", words[1:]
    if re.fullmatch(r"(.*/)?python(3(\.\d+)?)?", prog):
        if len(words) > 2 and words[1] == "-m":
            return "python", "-m " + words[2], words[3:]
        if len(words) > 1 and not words[1].startswith("-"):
            return "python", words[1], words[2:]
        return "python", None, words[1:]
    return prog, None, words[1:]


def check_paths(words: list[str]) -> list[str]:
    """The relative repository paths among the words that do not exist (outputs and placeholders excepted)."""
    missing = []
    for word in words:
        word = word.strip("[]")
        value = word.split("=", 1)[1] if "=" in word and not word.startswith(("-", "/", ".")) else word
        if "/" not in value or value.startswith(("/", "-", "$", "http")) or "(" in value or value.endswith("..."):
            continue
        if value.startswith(_OUTPUTS):
            continue
        if value.startswith(".venv/bin/"):
            path = Path(sys.executable).parent / value[len(".venv/bin/"):]
        else:
            path = ROOT / _PLACEHOLDER.split(value)[0]
        if not path.exists():
            missing.append(value)
    return missing


def check_module(target: str) -> str | None:
    import importlib.util

    if target.startswith("-m "):
        name = target[3:]
        try:
            found = importlib.util.find_spec(name) is not None
        except ModuleNotFoundError:
            found = False
        return None if found else f"no module {name}"
    return None if (ROOT / target).is_file() else f"no script {target}"


@functools.cache
def check_app_overrides(args: tuple[str, ...]) -> None:
    """The app's own checks on the overrides, without starting Hydra's app: the range rewrite, Hydra's
    parser, the back ends installed, every swept config-group value an existing option, and the first
    configuration (every sweep at its first value) composed with Hydra's config and validated."""
    from hydra import compose, initialize_config_dir
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from omegaconf import OmegaConf

    from puma_bench.app import cli
    from puma_bench.app.config import validate
    from puma_bench.app.searchpath import register
    from puma_bench.core.paths import conf_dir, to_plain

    register()
    inspect_only = bool(cli._NO_VALIDATION & set(args))
    args = cli.rewrite_ranges(args, multirun=not inspect_only)
    overrides = [a for a in args if not a.startswith("-")]
    cli.check_backend(overrides)
    first = []
    for o in OverridesParser.create().parse_overrides(overrides):
        if not o.is_sweep_override():
            first.append(o.input_line)
            continue
        values = list(o.sweep_string_iterator())
        key = o.get_key_element()
        if cli._is_group(key) and not key.startswith("hydra/"):
            for v in values:
                assert (conf_dir() / key / f"{v}.yaml").is_file(), f"{key}={v}: no conf/{key}/{v}.yaml"
        first.append(f"{key}={values[0]}")
    with initialize_config_dir(config_dir=str(conf_dir()), version_base="1.3"):
        cfg = compose("config", overrides=first, return_hydra_config=True)
    plain = OmegaConf.to_container(cfg, resolve=False)
    plain.pop("hydra", None)
    _validate(json.dumps(plain, sort_keys=True), validate, to_plain)


@functools.cache
def _validate(plain_json: str, validate, to_plain) -> None:
    """The app's validation of one composed config; once per distinct config (many commands differ only in
    what they sweep, and a sweep is checked at its first value)."""
    from omegaconf import OmegaConf

    validate(to_plain(OmegaConf.create(json.loads(plain_json))))


def check_command(command: str, options: dict) -> list[str]:
    """What is wrong with a plain command line (empty: nothing)."""
    problems = []
    for words in _parts(command):
        kind, target, args = _program(words)
        if options.get("paths", True):
            # another program's key=value words are its settings, not paths (printf's Slurm settings)
            words_ = args if kind == "python" else [w for w in words[1:] if "=" not in w]
            problems += [f"no such path: {p}" for p in check_paths(words_)]
        if kind != "python":
            continue
        if target is None:
            problems.append(f"a python call without a module or script: {' '.join(words)}")
            continue
        if target.startswith("-m ") or target.endswith(".py"):
            why = check_module(target)
            if why:
                problems.append(why)
                continue
        if target == "-m puma_bench" and options.get("overrides", True):
            try:
                check_app_overrides(tuple(a for a in args if not a.startswith("[")))
            except Exception as err:   # the app's own errors (UsageError, ConfigError, Hydra's)
                problems.append(f"{type(err).__name__}: {' '.join(str(err).split())}")
    return problems


# ---------------------------------------------------------------------------------------------- the tests
def _plain_ids():
    return [pytest.param(c, id=f"{c.page}:{c.line}") for p in all_pages().values() for c in p.plain]


def test_every_page_is_read_and_every_shown_command_is_listed():
    pages = all_pages()
    shown = {(s.page, s.command) for p in pages.values() for s in p.shown}
    assert shown == set(RUN), ("shown commands not in RUN (add them with their reason): "
                               f"{sorted(shown - set(RUN))}; listed but not shown: {sorted(set(RUN) - shown)}")
    assert sum(len(p.plain) for p in pages.values()) > 20 and "README.md" in pages


@pytest.mark.parametrize("command", _plain_ids())
def test_plain_command_is_valid(command: Plain):
    rule = rule_for(command.command)
    assert rule is not None, (f"{command.page}:{command.line}: `{command.command}` is neither shown with its "
                              "output (and run) nor matched by a CHECK_ONLY rule giving the reason it is not run")
    problems = check_command(command.command, rule[1])
    assert not problems, f"{command.page}:{command.line}: `{command.command}`: " + "; ".join(problems)


@pytest.mark.parametrize("page", [p for p in PAGES if read_page(p).shown])
def test_shown_outputs_are_the_real_ones(page, tmp_path):
    for shown in read_page(page).shown:
        proc = run_shown(shown, tmp_path)
        why = mismatch(shown, proc)
        assert why is None, _report(shown, proc, why)


def test_every_relative_link_resolves():
    for page in PAGES:
        text = re.sub(r"```.*?```", "", (ROOT / page).read_text(), flags=re.S)
        for target in re.findall(r"\]\(([^)\s]+)\)", text):
            if not re.match(r"[a-z]+:", target):
                assert ((ROOT / page).parent / target.split("#")[0]).exists(), f"{page}: broken link {target}"


# a few checks that the checker sees what it should (a runner that passes everything proves nothing)
def test_the_checker_catches_stale_outputs_and_bad_commands():
    out = ["gen    0/3  evals      8  HV 0.7236  archive HV 0.7317 (7 pts)  diverged 0     0.1 s",
           "done: final HV 0.7352, archive HV 0.7524, elapsed time 0.1015 s; results in experiments/smoke/"
           "2026-12-18_11-43-33"]
    real = [out[0].replace("0.1 s", "2.3 s"), "validating the configs ...", "x",
            out[1].replace("0.1015", "9.5").replace("11-43-33", "12-00-00")]
    assert align([out[0], WILDCARD, out[1]], real) is not None            # times, stamps and optional lines
    assert align([out[0], out[1]], real) is None                           # an unshown line needs '...'
    assert align([out[0], WILDCARD, out[1].replace("0.7524", "0.7525")], real) is None   # HV digits count
    assert check_command("python -m puma_bench pop_size=1", {})
    assert check_command("python -m puma_bench operators=sbx_pm,nope", {})
    assert check_command("python -m puma_bench.nope experiments/", {})
    assert check_command("python -m puma_bench.runs conf/nope.yaml", {})
    assert check_command("python -m puma_bench experiment=smoke seed=0..3 --cfg job", {})   # a sweep shows no config
    assert not check_command("python -m puma_bench experiment=smoke seed=0..3 hydra.sweep.dir=/tmp/x", {})
    page = read_page("x.md", "```console\n$ python -m puma_bench\nline\n...\n```\n```bash\npython -m a \\\n"
                     "  b=1   # c\n```\n")
    assert [(s.command, s.output) for s in page.shown] == [("python -m puma_bench", ["line", "..."])]
    assert [p.command for p in page.plain] == ["python -m a b=1"]


# ---------------------------------------------------------------------------------------------- --update
def updated_output(shown: Shown, actual: list[str]) -> tuple[list[str], bool]:
    """The shown output rewritten from the actual one, keeping its ``...`` lines; (lines, True if by shape)."""
    path = align(shown.output, actual, same=lambda a, b: shape(a) == shape(b))
    if path is None:
        return actual, False
    return [shown.output[k] if j is None else actual[j] for k, j in enumerate(path)], True


def update(pages: list[str]) -> int:
    status = 0
    for page in pages:
        parsed = read_page(page)
        if not parsed.shown:
            continue
        lines = (ROOT / page).read_text().splitlines()
        with tempfile.TemporaryDirectory() as tmp:
            new = []
            for shown in parsed.shown:
                proc = run_shown(shown, Path(tmp))
                if proc.returncode != expected_status(shown):
                    print(f"{page}:{shown.line}: $ {shown.command}: exit {proc.returncode}\n{proc.stdout}",
                          file=sys.stderr)
                    status = 1
                out, by_shape = updated_output(shown, proc.stdout.splitlines())
                if not by_shape:
                    print(f"warning: {page}:{shown.line}: $ {shown.command}: the output changed shape; "
                          "replaced whole: trim it with '...'", file=sys.stderr)
                new.append((shown, out))
        for shown, out in reversed(new):
            lines[shown.start:shown.end] = [shown.indent + ln if ln else ln for ln in out]
        (ROOT / page).write_text("\n".join(lines) + "\n")
        print(f"{page}: {len(new)} shown output(s) regenerated")
    return status


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description="Regenerate the shown outputs of README.md and docs/*.md.")
    parser.add_argument("--update", action="store_true", help="run every shown command and write its output")
    parser.add_argument("pages", nargs="*", help=f"pages (default: all of {', '.join(PAGES)})")
    ns = parser.parse_args()
    if not ns.update:
        parser.error("nothing to do: pass --update (the checks run under pytest)")
    os.chdir(ROOT)
    sys.exit(update(ns.pages or PAGES))
