"""Every shell command shown in README.md and docs/*.md runs.

A shell command is a line of a fenced block marked ``bash``, ``sh``, ``shell`` or ``console``
(in ``console`` blocks, the lines that start with ``$``), with ``\\``-continued lines joined and
comments dropped; ``a && b`` is two commands. Each runs for real in a subprocess, through
``bash -c``, with this interpreter's ``bin/`` first on PATH (what activating the venv does:
``python`` is the venv's) and the repository first on PYTHONPATH. The commands of one page
run in one temporary working directory, in page order, so a command can use what an earlier
one wrote (``--resume``, evaluating a run dir); running one test alone first runs the page's
earlier commands. Budgets are made tiny where a flag allows (``tiny_flags``: appended, and
later flags win in tyro and argparse). A trailing comment ``# exits 2`` says which exit status
a command must give (default 0).

A usage synopsis (``[--optional FLAGS]``, ``{a,b,c}`` alternatives) runs as its instances: the
optional groups dropped, one instance per alternative, each alternative in a fresh
directory of its own (they stand for separate runs); a synopsis without alternatives runs in
its page's directory like any command. A ``<placeholder>`` cannot run: write the command out,
or mark the block ``text``.

Commands that cannot run in a test are in ``SKIPPED``, each with its reason. A command that
is neither run nor in ``SKIPPED`` cannot exist: every command found is a test, and one that
cannot be run fails, naming the command. A ``SKIPPED`` entry that no page shows any more fails
too.

``python`` blocks are not run here (the README's environment example runs in
``tests/test_readme.py``; the others train for minutes or are fragments, and the notebooks
are executed by their own tests): each is parsed and its imports are executed, so a renamed
module or function fails here.

Modules whose commands another test already runs are in ``SKIPPED_MODULES`` (the report:
``tests/test_report.py``; the claims: ``tests/test_claims.py``). The generated doc tables are checked by ``tests/test_doc_tables.py``.

The command tests are ``slow`` and ``docs_commands`` (tiny training runs and the benchmarks:
~25 min together on the 2-core CPU, so ``.ci/run`` leaves them out); the rest take seconds
and run in the default pass.
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import itertools
import json
import os
import re
import shlex
import subprocess
import sys
import textwrap
import typing
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PAGES = ["README.md", *sorted(str(p.relative_to(REPO)) for p in (REPO / "docs").glob("*.md"))]
SHELL_LANGUAGES = {"bash", "sh", "shell", "console"}
PYTHON_LANGUAGES = {"python", "py"}

# Commands that cannot run in a test: exact text (comment removed, whitespace collapsed) -> reason.
SKIPPED: dict[str, str] = {
    "python3 -m venv .venv": "the test runs in the interpreter it was started with, whose venv already holds the package",
    ". .venv/bin/activate": "the test runs every command with this interpreter's bin/ first on PATH, which is what it does",
    'pip install -e ".[dev]"': "already installed (the tests run in that venv); installing would change the venv under the running tests",
    'pip install -e ".[report]"': "already installed (matplotlib is in the dev extra); installing would change the running venv",
    'pip install -e ".[tensorboard]"': "already installed (tensorboardX is in the dev extra); installing would change the running venv",
    "bash .ci/run": "runs the whole test suite, this file included: it would recurse",
    "tensorboard --logdir runs": "starts a server that never exits (and tensorboard itself is not a dependency)",
    "python -m benchmarks.race --algos eppo ppo --seeds 0 1 --budget-minutes 4 --keep --out results/race.json":
        "--keep adds to an earlier full race's results/race.json, which the page's directory does not hold (and a "
        "tiny race refuses to keep rows of another size); tests/test_race.py runs --keep",
}

# Modules whose every command is left to another test (runs of them here would repeat it).
SKIPPED_MODULES: dict[str, str] = {
    "benchmarks.report": "tests/test_report.py runs the report end to end on its --tiny budget (~11 min each), "
                         "--from-json and --resume included",
    "benchmarks.claims": "tests/test_claims.py runs the claims end to end on its --tiny budget, --from-json and "
                         "--resume included, and --rerun with its training faked",
}

# Tiny budgets, the values of tests/tiny.py's tiny_config (and tests/test_train_cli.py's TINY), so
# these runs share compiled programs with the other tests through the session's compilation cache.
TINY_SAC_TOTAL_STEPS = 112  # 4 warm-up steps and 10 iterations of 8 envs
TINY_SAC = [
    "--num-envs", "8", "--lr-final-fraction", "0.3", "--actor-widths", "16", "--critic-widths", "16",
    "--batch-size", "16", "--buffer-size", "256", "--warmup-steps", "32", "--updates-per-step", "2",
    "--eval-every", "32", "--eval-episodes", "8", "--env.substeps", "2",
]
TINY_PPO_TOTAL_STEPS = 160  # 5 rollouts of 8 envs x 4 steps
TINY_PPO = [
    "--num-envs", "8", "--unroll-length", "4", "--epochs", "2", "--minibatches", "2", "--lr-final-fraction", "0.3",
    "--actor-widths", "16", "--critic-widths", "16", "--eval-every", "64", "--eval-episodes", "8", "--env.substeps", "2",
]
# What benchmarks.report --tiny runs the two throughput scripts with (collect.run_throughput).
TINY_ENV_THROUGHPUT = ["--sizes", "32", "--steps", "5", "--min-seconds", "0.05"]
TINY_TRAIN_THROUGHPUT = ["--tiny", "--presets", "default"]
TINY_RESUME_CHECK = ["--total-steps", str(TINY_SAC_TOTAL_STEPS), "--checkpoint-every", "32", "--kills", "1"]

TIMEOUT_S = {"benchmarks.report": 3600, "benchmarks.compile_time": 1800}
DEFAULT_TIMEOUT_S = 1200


# --------------------------------------------------------------------------- finding commands


@dataclasses.dataclass(frozen=True)
class Command:
    """One shell command of a page, as a test runs it."""

    page: str
    line: int
    text: str
    """The command as shown: comment removed, continuations joined, whitespace collapsed."""
    instance: str
    """What runs: ``text`` itself, or one instance of a synopsis."""
    order: int
    """Position among the page's commands (instances of one synopsis share it)."""
    expected_status: int = 0
    fresh_dir: bool = False
    """An alternative of a synopsis: runs in a directory of its own."""
    problem: str | None = None
    """Why it cannot run (then the test fails with it)."""

    @property
    def id(self) -> str:
        return f"{self.page}:{self.line}:{self.instance}"


def fenced_blocks(markdown: str) -> list[tuple[str, int, list[str]]]:
    """(language, line number of the first content line, lines) of every fenced block."""
    blocks, lines, i = [], markdown.splitlines(), 0
    while i < len(lines):
        opening = re.match(r"^\s*(`{3,}|~{3,})\s*([\w+-]*)", lines[i])
        if not opening:
            i += 1
            continue
        fence, language, start, body = opening.group(1), opening.group(2).lower(), i + 2, []
        i += 1
        while i < len(lines) and not lines[i].strip().startswith(fence):
            body.append(lines[i])
            i += 1
        blocks.append((language, start, body))
        i += 1
    return blocks


def _outside_quotes(text: str):
    """(index, char, quoted) for every char, quoted meaning inside '...' or "..."."""
    quote = None
    for i, char in enumerate(text):
        if quote:
            if char == quote:
                quote = None
            yield i, char, True
        elif char in "'\"":
            quote = char
            yield i, char, True
        else:
            yield i, char, False


def split_comment(text: str) -> tuple[str, str]:
    """(command, comment) split at a ``#`` that starts a word outside quotes."""
    for i, char, quoted in _outside_quotes(text):
        if char == "#" and not quoted and (i == 0 or text[i - 1].isspace()):
            return text[:i].strip(), text[i + 1:].strip()
    return text.strip(), ""


def split_and(text: str) -> list[str]:
    """The commands of ``a && b && c`` (``&&`` outside quotes)."""
    parts, start = [], 0
    for i, char, quoted in _outside_quotes(text):
        if char == "&" and not quoted and text[i:i + 2] == "&&" and i >= start:
            parts.append(text[start:i])
            start = i + 2
    parts.append(text[start:])
    return [" ".join(p.split()) for p in parts if p.strip()]


def shell_lines(language: str, start: int, body: list[str]) -> list[tuple[int, str]]:
    """(line number, logical line) of a shell block: continuations joined, comments and output dropped."""
    out, pending, pending_line = [], "", 0
    for offset, raw in enumerate(body):
        line = raw.rstrip()
        if not pending:
            pending_line = start + offset
            if language == "console":
                if not line.lstrip().startswith("$ "):
                    continue  # output
                line = line.lstrip()[2:]
        else:
            line = line.strip()
            if language == "console" and line.startswith("> "):
                line = line[2:]
        if line.endswith("\\"):
            pending += line[:-1].rstrip() + " "
            continue
        logical = (pending + line).strip()
        pending = ""
        if logical and not logical.startswith("#"):
            out.append((pending_line, logical))
    return out


def _words(text: str) -> list[str]:
    """Whitespace-separated words, keeping quoted spaces inside their word and the quotes."""
    words, current = [], ""
    for _, char, quoted in _outside_quotes(text):
        if char.isspace() and not quoted:
            if current:
                words.append(current)
            current = ""
        else:
            current += char
    return words + ([current] if current else [])


def synopsis_instances(text: str) -> tuple[list[str], str | None] | None:
    """None for a plain command; for a synopsis, (its instances, why it cannot run or None).

    ``[...]`` groups (optional, may nest) are dropped with a ``...`` after them; each ``{a,b}``
    word is one of its alternatives; ``<...>`` is a placeholder nothing can fill.
    """
    words, kept, depth, synopsis = _words(text), [], 0, False
    for word in words:
        unquoted = "".join(c for _, c, q in _outside_quotes(word) if not q)
        if depth == 0 and not unquoted.startswith("["):
            if unquoted in ("...", ".."):
                synopsis = True
                continue
            kept.append(word)
            continue
        synopsis = True
        depth += unquoted.count("[") - unquoted.count("]")
        depth = max(depth, 0)
    choices = []
    for word in kept:
        match = re.fullmatch(r"([^{}]*)\{([^{}]*,[^{}]*)\}([^{}]*)", word)
        if match and not word.startswith(("'", '"')):
            synopsis = True
            choices.append([match.group(1) + alt + match.group(3) for alt in match.group(2).split(",")])
        else:
            choices.append([word])
    placeholders = re.findall(r"<[^<>]+>", " ".join(kept))
    if not synopsis and not placeholders:
        return None
    problem = None
    if placeholders:
        problem = f"a placeholder ({' '.join(placeholders)}) cannot run: write the command out, or mark the block text"
    return [" ".join(combo) for combo in itertools.product(*choices)], problem


def shell_problem(text: str) -> str | None:
    """Why a command cannot be given tiny flags and run (pipes, redirections, lists), else None."""
    words = _words(text)
    operators = [w for w in words if w in ("|", "||", ";", ">", ">>", "<", "&", "2>&1") or "$(" in w or "`" in w]
    if operators:
        return (f"shell syntax {operators} is not run here: show one command per line, or add it to SKIPPED "
                "with the reason")
    return None


def expected_status(comment: str) -> int:
    """The exit status a comment such as ``exits 2`` or ``exit status 130`` asks for (default 0)."""
    match = re.search(r"\bexit(?:s|s with)?(?: status)? (\d+)\b", comment)
    return int(match.group(1)) if match else 0


def page_commands(page: str) -> list[Command]:
    """Every shell command of a page, synopses expanded, in page order."""
    commands, order = [], 0
    for language, start, body in fenced_blocks((REPO / page).read_text()):
        if language not in SHELL_LANGUAGES:
            continue
        for line, logical in shell_lines(language, start, body):
            command_text, comment = split_comment(logical)
            for text in split_and(command_text):
                status = expected_status(comment)
                synopsis = None if text in SKIPPED else synopsis_instances(text)
                if synopsis is None:
                    problem = None if text in SKIPPED else shell_problem(text)
                    commands.append(Command(page, line, text, text, order, status, problem=problem))
                else:
                    instances, problem = synopsis
                    for instance in instances:
                        commands.append(Command(page, line, text, instance, order, status, len(instances) > 1, problem))
                order += 1
    return commands


def all_commands() -> list[Command]:
    return [c for page in PAGES for c in page_commands(page)]


# --------------------------------------------------------------------------- tiny budgets


def _module(argv: list[str]) -> str | None:
    """The module of ``[VAR=value ...] python -m MODULE ...``, else None."""
    words = list(itertools.dropwhile(lambda w: re.fullmatch(r"[A-Za-z_]\w*=.*", w), argv))
    if len(words) >= 3 and re.fullmatch(r"python3?(\.\d+)?", os.path.basename(words[0])) and words[1] == "-m":
        return words[2]
    return None


def _flag_value(argv: list[str], flag: str) -> str | None:
    """The last value given to ``flag`` (``--flag V`` or ``--flag=V``)."""
    value = None
    for i, word in enumerate(argv):
        if word == flag and i + 1 < len(argv):
            value = argv[i + 1]
        elif word.startswith(flag + "="):
            value = word[len(flag) + 1:]
    return value


def _train_tiny(argv: list[str], workdir: Path) -> list[str]:
    """Tiny flags for python -m seac_jax.train: the tiny shapes, and a total scaled like the one asked."""
    from seac_jax.configs import preset, spec

    if "--resume" in argv:
        # The run's config.json holds the tiny shapes it was started with; a new total is
        # scaled like the one given.
        run_dir = _flag_value(argv, "--run-dir") or os.path.join("runs", f"{_flag_value(argv, '--algo') or 'seac'}-0")
        config_path = workdir / run_dir / "config.json"
        algo = json.loads(config_path.read_text())["algo"] if config_path.exists() else "seac"
        extra = []
    else:
        algo = _flag_value(argv, "--algo") or "seac"
        extra = TINY_SAC if spec(algo).family == "sac" else TINY_PPO
    sac = spec(algo).family == "sac"
    tiny_total = TINY_SAC_TOTAL_STEPS if sac else TINY_PPO_TOTAL_STEPS
    asked = _flag_value(argv, "--total-steps")
    if asked is not None:
        # In proportion to the preset's total, whole iterations of the tiny run (8 transitions
        # for SAC, one 32-transition rollout for PPO), past the SAC warm-up's 32.
        share = int(asked) / preset(_flag_value(argv, "--preset") or "default", algo).total_steps
        iteration = 8 if sac else 32
        total = max(40 if sac else 32, round(tiny_total * share / iteration) * iteration)
        extra = [*extra, "--total-steps", str(total)]
    elif "--resume" not in argv:
        extra = [*extra, "--total-steps", str(tiny_total)]
    final = [] if "--final-episodes" in argv else ["--final-episodes", "16"]  # the evaluate command's count
    return [*extra, "--no-progress", *final]


def tiny_flags(argv: list[str], workdir: Path) -> tuple[list[str], list[str]]:
    """(flags inserted before a trailing ``--extra``, flags appended) that make a command's budget tiny."""
    module = _module(argv)
    if module is None or "--help" in argv or "-h" in argv:
        return [], []
    if module == "seac_jax.train":
        return [], _train_tiny(argv, workdir)
    if module == "seac_jax.evaluate":
        return [], ["--episodes", "16"]
    if module == "benchmarks.report":
        return [], ([] if "--from-json" in argv else ["--tiny", "--seeds", "1"])
    if module == "benchmarks.env_throughput":
        return [], TINY_ENV_THROUGHPUT
    if module == "benchmarks.train_throughput":
        return [], TINY_TRAIN_THROUGHPUT + ([] if "--algos" in argv else ["--algos", "sac", "eppo"])
    if module == "benchmarks.compile_time":
        return [], ([] if "--algos" in argv else ["--algos", "seac"])  # no smaller switch: one algorithm
    if module == "benchmarks.race":
        return [], ["--tiny"]
    if module == "benchmarks.resume_check":
        train = TINY_SAC if (_flag_value(argv, "--algo") or "seac") in ("seac", "sac") else TINY_PPO
        return TINY_RESUME_CHECK, ([] if "--extra" in argv else ["--extra"]) + train
    return [], []


def command_line(command: Command, workdir: Path) -> str:
    """The shell text that runs: the instance with its tiny flags."""
    argv = shlex.split(command.instance)
    before, after = tiny_flags(argv, workdir)
    if "--extra" in argv:
        at = argv.index("--extra")
        argv = argv[:at] + before + argv[at:]
    else:
        argv = argv + before
    return shlex.join(argv + after)


# --------------------------------------------------------------------------- running them


def _environment() -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["PYTHONPATH"] = os.pathsep.join(p for p in [str(REPO), env.get("PYTHONPATH", "")] if p)
    env.setdefault("VIRTUAL_ENV", str(Path(sys.executable).parent.parent))
    return env


@dataclasses.dataclass
class Outcome:
    shell: str
    status: int | None
    output: str


class PageRunner:
    """Runs the pages' commands, each once, a page's earlier commands first, in its directory."""

    def __init__(self, tmp_path_factory):
        self.tmp = tmp_path_factory
        self.dirs: dict[str, Path] = {}
        self.outcomes: dict[str, Outcome] = {}
        self.commands = all_commands()

    def workdir(self, command: Command) -> Path:
        key = command.id if command.fresh_dir else command.page
        if key not in self.dirs:
            self.dirs[key] = self.tmp.mktemp(re.sub(r"\W+", "_", key)[:40])
        return self.dirs[key]

    def run(self, command: Command) -> Outcome:
        if command.id in self.outcomes:
            return self.outcomes[command.id]
        for earlier in self.commands:
            if earlier.page == command.page and earlier.order < command.order and self._runnable(earlier):
                self.run(earlier)
        workdir = self.workdir(command)
        shell = command_line(command, workdir)
        timeout = TIMEOUT_S.get(_module(shlex.split(command.instance)) or "", DEFAULT_TIMEOUT_S)
        try:
            done = subprocess.run(["bash", "-c", shell], cwd=workdir, env=_environment(), capture_output=True,
                                  text=True, timeout=timeout, check=False)
            outcome = Outcome(shell, done.returncode, done.stdout + done.stderr)
        except subprocess.TimeoutExpired as err:
            text = lambda out: out.decode(errors="replace") if isinstance(out, bytes) else (out or "")  # noqa: E731
            outcome = Outcome(shell, None, f"timed out after {timeout} s\n{text(err.stdout)}{text(err.stderr)}")
        self.outcomes[command.id] = outcome
        return outcome

    @staticmethod
    def _runnable(command: Command) -> bool:
        return (command.text not in SKIPPED and command.problem is None and not command.fresh_dir
                and _module(shlex.split(command.text)) not in SKIPPED_MODULES)


@pytest.fixture(scope="module")
def runner(tmp_path_factory):
    return PageRunner(tmp_path_factory)


COMMANDS = all_commands()


# Too long for CI's time (bash .ci/run leaves it out): ~30 tiny training runs and the
# benchmarks, ~25 min on the 2-core CPU; run it with `python -m pytest -m docs_commands`.
@pytest.mark.slow
@pytest.mark.docs_commands
@pytest.mark.parametrize("command", COMMANDS, ids=[c.id for c in COMMANDS])
def test_doc_command_runs(command: Command, runner: PageRunner):
    if command.text in SKIPPED:
        pytest.skip(SKIPPED[command.text])
    if _module(shlex.split(command.text)) in SKIPPED_MODULES:
        pytest.skip(SKIPPED_MODULES[_module(shlex.split(command.text))])
    assert command.problem is None, f"{command.page}:{command.line}: {command.text!r}: {command.problem}"
    outcome = runner.run(command)
    earlier = [c.id for c in runner.commands if c.id in runner.outcomes and c.page == command.page
               and c.order < command.order and runner.outcomes[c.id].status != c.expected_status]
    assert outcome.status == command.expected_status, (
        f"{command.page}:{command.line}: `{command.text}` ran as\n    {outcome.shell}\n"
        f"and exited {outcome.status}, not {command.expected_status}"
        + (f" (earlier commands of the page that failed: {earlier})" if earlier else "")
        + f"; its output ends:\n{outcome.output[-6000:]}"
    )


def test_every_skipped_command_is_still_shown():
    shown = {c.text for c in COMMANDS}
    stale = sorted(set(SKIPPED) - shown)
    assert not stale, f"SKIPPED names commands no page shows any more (remove them): {stale}"
    modules = {_module(shlex.split(c.text)) for c in COMMANDS}
    stale_modules = sorted(set(SKIPPED_MODULES) - modules)
    assert not stale_modules, f"SKIPPED_MODULES names modules no page runs any more (remove them): {stale_modules}"


def test_the_pages_show_commands():
    # The extraction itself: the README's main command is found and split at &&.
    readme = [c for c in COMMANDS if c.page == "README.md"]
    assert any(_module(shlex.split(c.instance)) == "seac_jax.train" for c in readme)
    assert all("&&" not in c.text for c in COMMANDS)


def test_the_command_parser_on_examples(tmp_path):
    assert split_and('python3 -m venv .venv && . .venv/bin/activate && pip install -e ".[dev]"') == [
        "python3 -m venv .venv", ". .venv/bin/activate", 'pip install -e ".[dev]"']
    assert split_comment("python -m x --a 1   # exits 2: a comment") == ("python -m x --a 1", "exits 2: a comment")
    assert split_comment('echo "a # b"') == ('echo "a # b"', "")
    assert expected_status("exits 2: already holds a run") == 2 and expected_status("train longer") == 0
    assert synopsis_instances('pip install -e ".[dev]"') is None
    instances, problem = synopsis_instances(
        "python -m seac_jax.train --algo {seac,ppo} --num-envs 1024 [--total-steps N] [--preset paper|default] "
        "[--sweep FIELD=V1,V2,..]... [--<any config field> VALUE]")
    assert instances == ["python -m seac_jax.train --algo seac --num-envs 1024",
                         "python -m seac_jax.train --algo ppo --num-envs 1024"] and problem is None
    assert synopsis_instances("python -m seac_jax.evaluate <run dir>")[1] is not None
    assert shell_problem("python -m x | tee log") is not None and shell_problem('echo "a | b"') is None
    assert shell_lines("bash", 1, ["python -m a \\", "    --b 1  # c", "# only a comment", ""]) == [(1, "python -m a --b 1  # c")]
    assert shell_lines("console", 1, ["$ ls runs", "seac-0"]) == [(1, "ls runs")]
    # Later flags win: the tiny ones appended after the page's own.
    from seac_jax.train import parse

    argv = shlex.split(command_line(Command("p", 1, "", "python -m seac_jax.train --num-envs 1024 --total-steps 12000000", 0),
                                    tmp_path))[3:]
    config, run, _ = parse(argv)
    assert config.num_envs == 8 and config.total_steps == 2 * TINY_SAC_TOTAL_STEPS and not run.progress
    assert argparse_last_wins()


def argparse_last_wins() -> bool:
    """argparse, which seac_jax.evaluate and the benchmarks use, keeps the last value of a repeated option."""
    import argparse

    parser = argparse.ArgumentParser()
    parser.add_argument("--episodes", type=int)
    parser.add_argument("--sizes", type=int, nargs="+")
    args = parser.parse_args(["--episodes", "1000", "--sizes", "1", "2", "--episodes", "16", "--sizes", "32"])
    return args.episodes == 16 and args.sizes == [32]


# --------------------------------------------------------------------------- python blocks


def python_blocks() -> list[tuple[str, int, str]]:
    return [(page, start, "\n".join(body)) for page in PAGES for language, start, body in fenced_blocks((REPO / page).read_text())
            if language in PYTHON_LANGUAGES]


PYTHON_BLOCKS = python_blocks()


@pytest.mark.parametrize("page,line,source", PYTHON_BLOCKS, ids=[f"{p}:{n}" for p, n, _ in PYTHON_BLOCKS])
def test_python_block_parses_and_its_imports_resolve(page, line, source):
    tree = ast.parse(source, filename=f"{page}:{line}")
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            exec(compile(ast.Module([node], []), f"{page}:{line + node.lineno - 1}", "exec"), {})  # noqa: S102
