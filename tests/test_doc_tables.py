"""Every generated table of the docs matches the code, and lists every field with its docstring."""

from __future__ import annotations

import dataclasses
import re

import pytest

from tests.doc_tables import ENV_UNITS, GENERATED, _markers, field_docstrings, generated_section


@pytest.mark.parametrize("page,name", list(GENERATED), ids=[f"{p}:{n}" for p, n in GENERATED])
def test_generated_section_matches_the_code(page, name):
    shown = generated_section(page, name)
    assert shown is not None, f"{page} lacks the markers {_markers(name)}"
    assert shown == GENERATED[(page, name)](), (
        f"{page}'s {name} table differs from the code: run python -m tests.doc_tables --write")


def test_env_table_lists_every_envparams_field_with_a_unit():
    from seac_jax.env_params import EnvParams

    names = [f.name for f in dataclasses.fields(EnvParams)]
    assert set(ENV_UNITS) == set(names), f"ENV_UNITS must name exactly EnvParams' fields: {sorted(set(ENV_UNITS) ^ set(names))}"
    shown = re.findall(r"^\| `(\w+)` \|", generated_section("docs/env.md", "env-params") or "", re.M)
    assert shown == names
    docs = field_docstrings(EnvParams)
    assert all(docs.get(n) for n in names), [n for n in names if not docs.get(n)]


def test_config_tables_list_every_field_with_its_docstring():
    from seac_jax.configs import PPOConfig, SACConfig

    for cls, name in ((SACConfig, "sac-config"), (PPOConfig, "ppo-config")):
        names = [f.name for f in dataclasses.fields(cls)]
        shown = re.findall(r"^\| `(\w+)` \|", generated_section("docs/algorithms.md", name) or "", re.M)
        assert shown == names, (name, sorted(set(shown) ^ set(names)))
        docs = field_docstrings(cls)
        assert all(docs.get(n) for n in names), [n for n in names if not docs.get(n)]
