"""The doc tables generated from the code (EnvParams' fields, the configs' fields, the run
options, the sweepable fields) and from the example report and claims run (the README's
headline, claims and env speed tables):
``python -m tests.doc_tables --write`` rewrites them in place; ``tests/test_doc_tables.py``
fails when a page's table differs from its source."""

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
# The example report the README quotes (its headline table is generated from report.json).
EXAMPLE_REPORT = "reports/2026-12-25-fresh-cpu2"
# The claims run the README quotes (its default-physics table is generated from claims.json).
EXAMPLE_CLAIMS = "reports/2026-12-18-claims"


# --------------------------------------------------------------------------- generated tables

# Units of the env constants, in the EnvParams table (a field without one fails the test).
ENV_UNITS = {
    "world_half_size": "m", "mass": "kg", "gravity": "m/s^2", "friction_coefficient": "1", "force_limit": "N",
    "max_speed": "m/s", "min_duration": "s", "max_duration": "s", "obstacle_radius": "m", "goal_radius": "m",
    "spawn_separation": "m", "goal_reward": "reward", "crash_reward": "reward", "distance_penalty": "reward/m",
    "energy_per_step": "J", "alpha_task": "1", "alpha_energy": "reward/J", "alpha_time": "reward/s",
    "mass_range": "kg", "friction_range": "1", "force_limit_range": "N", "mass_change_range": "kg",
    "mass_change_within": "s", "max_steps": "control steps", "substeps": "phases", "goal_on_path": "bool",
}


def field_docstrings(cls) -> dict[str, str]:
    """The docstring under each field of a dataclass (and its bases), whitespace collapsed."""
    docs = {}
    for klass in reversed(cls.__mro__):
        try:
            source = textwrap.dedent(inspect.getsource(klass))
        except (OSError, TypeError):
            continue
        body = ast.parse(source).body[0].body
        for node, after in zip(body, body[1:]):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(after, ast.Expr)
                    and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)):
                docs[node.target.id] = " ".join(after.value.value.split())
    return docs


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _value(value) -> str:
    if isinstance(value, tuple):
        return "(" + ", ".join(map(str, value)) + ")"
    if isinstance(value, float):
        return repr(value)
    if type(value).__name__ == "EnvParams":
        return "EnvParams() ([env.md](env.md))"
    return str(value)


def _table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]
    return "\n".join(lines + ["| " + " | ".join(_cell(c) for c in row) + " |" for row in rows])


def env_params_table() -> str:
    from seac_jax.env_params import EnvParams

    docs = field_docstrings(EnvParams)
    rows = []
    for f in dataclasses.fields(EnvParams):
        kind = "traced" if f.metadata.get("pytree_node", True) else "static"
        if f.metadata.get("range"):
            kind = "traced range (set or not: static)"
        rows.append([f"`{f.name}`", f"`{_value(f.default)}`", ENV_UNITS.get(f.name, "?"), kind, docs.get(f.name, "")])
    return _table(["field", "default", "unit", "kind", "meaning"], rows)


def config_table(algo: str) -> str:
    """Every field of an algorithm family's config: kind, value in each preset, docstring."""
    from seac_jax.configs import PRESET_NAMES, preset, spec

    cls = spec(algo).config_class
    docs = field_docstrings(cls)
    presets = {name: preset(name, algo) for name in PRESET_NAMES}
    # A preset value that follows num_envs (the paper's update-to-data ratio 1) is shown as such.
    halved = {name: preset(name, algo, num_envs=presets[name].num_envs // 2) for name in PRESET_NAMES}
    algos = typing.get_args(typing.get_type_hints(cls)["algo"])
    # Where another algorithm of the family departs from the preset (configs.ALGO_PRESETS).
    others = {a: {name: preset(name, a) for name in PRESET_NAMES} for a in algos if a != algo}
    rows = []
    for f in dataclasses.fields(cls):
        kind = "traced" if f.metadata.get("traced") else "static"
        cells = []
        for name in PRESET_NAMES:
            value = getattr(presets[name], f.name)
            if f.name == "algo":
                cells.append(" or ".join(f"`{a}`" for a in algos))
            elif f.name != "num_envs" and getattr(halved[name], f.name) != value:
                cells.append(f"`num_envs` ({_value(value)} at {presets[name].num_envs} envs)")
            else:
                cells.append(f"`{_value(value)}`" if "EnvParams" not in _value(value) else _value(value))
            if f.name != "algo":
                cells[-1] += "".join(f" (`{_value(getattr(p[name], f.name))}` for {a})" for a, p in others.items()
                                     if getattr(p[name], f.name) != value)
        rows.append([f"`{f.name}`", kind, *cells, docs.get(f.name, "")])
    return _table(["field", "kind", *(f"`{n}` preset" for n in PRESET_NAMES), "meaning"], rows)


def run_options_table() -> str:
    from seac_jax.train import RunOptions

    docs = field_docstrings(RunOptions)
    rows = [["`--algo {" + ",".join(_algos()) + "}`", "`seac`", "The algorithm (its config class gives the other flags)."],
            ["`--seed S` / `--seed S1,S2,..`", "`0`", "Seed of the run; a comma-separated list trains those seeds as members."]]
    hints = typing.get_type_hints(RunOptions)
    for f in dataclasses.fields(RunOptions):
        flag, default = "--" + f.name.replace("_", "-"), f.default
        choices = typing.get_args(hints[f.name]) if typing.get_origin(hints[f.name]) is typing.Literal else ()
        if isinstance(default, bool):
            flag = f"{flag}` / `--no-{f.name.replace('_', '-')}"
        elif f.name == "sweep":
            flag, default = "--sweep FIELD=V1,V2,..", "none"
        elif choices:
            flag = f"{flag} {{{','.join(choices)}}}"
        else:
            hint = hints[f.name]
            numbers = {int: "N", float: "S", int | None: "N"}
            metavar = numbers.get(hint, "HOST:PORT" if f.name == "coordinator" else "DIR")
            flag = f"{flag} {metavar}"
        rows.append([f"`{flag}`", f"`{_value(default)}`", docs.get(f.name, "")])
    return _table(["flag", "default", "meaning"], rows)


def _algos() -> tuple[str, ...]:
    from seac_jax.configs import ALGOS

    return ALGOS


def sweepable_list() -> str:
    from seac_jax.configs import preset
    from seac_jax.members import env_number_fields, sweepable_fields

    env = set(env_number_fields())
    lines = []
    for algo, label in (("seac", "SEAC, SAC"), ("ppo", "PPO, elastic PPO")):
        own = [f"`{n}`" for n in sweepable_fields(preset("default", algo)) if n not in env]
        lines.append(f"* {label}: {', '.join(own)};")
    lines.append(f"* every algorithm, the env's numbers: {', '.join(f'`{n}`' for n in env_number_fields())}.")
    return "\n".join(lines)


def example_report() -> dict:
    """The example report's report.json, read."""
    return json.loads((REPO / EXAMPLE_REPORT / "report.json").read_text())


def report_summary() -> str:
    """The README's headline table, from the example report's report.json."""
    from benchmarks.report.tables import summary_table

    return summary_table(example_report())


def env_throughput() -> str:
    """The README's env speed table, from the example report's run of ``benchmarks.env_throughput``."""
    from benchmarks.report.tables import env_throughput_table

    return env_throughput_table(example_report()["throughput"]["env"])


def claims_side_by_side() -> str:
    """The README's claims table, from the example claims run's claims.json."""
    from benchmarks.claims.markdown import side_by_side_table

    return side_by_side_table(json.loads((REPO / EXAMPLE_CLAIMS / "claims.json").read_text())["runs"])


GENERATED = {
    ("docs/env.md", "env-params"): env_params_table,
    ("docs/algorithms.md", "sac-config"): lambda: config_table("seac"),
    ("docs/algorithms.md", "ppo-config"): lambda: config_table("ppo"),
    ("docs/cli.md", "run-options"): run_options_table,
    ("docs/cli.md", "sweepable-fields"): sweepable_list,
    ("README.md", "report-summary"): report_summary,
    ("README.md", "claims-side-by-side"): claims_side_by_side,
    ("README.md", "env-throughput"): env_throughput,
}


def _markers(name: str) -> tuple[str, str]:
    return (f"<!-- generated: {name} (python -m tests.doc_tables --write) -->", f"<!-- end generated: {name} -->")


def generated_section(page: str, name: str) -> str | None:
    """What a page holds between a generated section's markers (None: no markers)."""
    begin, end = _markers(name)
    text = (REPO / page).read_text()
    if begin not in text or end not in text:
        return None
    return text.split(begin, 1)[1].split(end, 1)[0].strip("\n")


def write_generated() -> list[str]:
    """Rewrite every generated section in place; returns the pages changed."""
    changed = []
    for (page, name), make in GENERATED.items():
        begin, end = _markers(name)
        path = REPO / page
        text = path.read_text()
        if begin not in text or end not in text:
            raise SystemExit(f"{page} has no markers for {name}: put {begin} and {end} where the table goes")
        head, rest = text.split(begin, 1)
        _, tail = rest.split(end, 1)
        new = f"{head}{begin}\n{make()}\n{end}{tail}"
        if new != text:
            path.write_text(new)
            changed.append(page)
    return changed


if __name__ == "__main__":
    if sys.argv[1:] != ["--write"]:
        raise SystemExit("usage: python -m tests.doc_tables --write   (rewrites the generated doc tables)")
    pages = write_generated()
    print(f"rewrote {', '.join(pages)}" if pages else "the generated tables were current")
