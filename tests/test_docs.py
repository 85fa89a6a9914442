"""The front door and the generated reference: the README stays short with the two commands at its top, and the
command-line reference (scripts/gen_docs.py, built into the site by docs/hooks.py) names every subcommand of
``cli.build_parser()``, each with every one of its options. Parameterised over the parser itself, so a new
subcommand or option is covered with no list to edit. mkdocs itself is not run here (``make docs`` builds the site,
strict, in CI)."""

from __future__ import annotations

import argparse
import functools
import importlib.util
import re
from pathlib import Path

import pytest

from mobman_mj import controllers, faults
from mobman_mj.cli import build_parser

ROOT = Path(__file__).resolve().parent.parent
README = ROOT / "README.md"
MAX_README_LINES = 250


@functools.cache
def gen_docs():
    spec = importlib.util.spec_from_file_location("gen_docs", ROOT / "scripts" / "gen_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@functools.cache
def pages() -> dict[str, str]:
    return gen_docs().generate()


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    for action in build_parser()._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    raise AssertionError("build_parser() has no subcommands")


SUBCOMMANDS = _subcommands()


def test_readme_is_short():
    n = len(README.read_text().splitlines())
    assert n <= MAX_README_LINES, f"README.md has {n} lines; the manual belongs in docs/ (at most {MAX_README_LINES})"


@pytest.mark.parametrize("command", ["make paper", "make test"])
def test_readme_starts_with_the_two_commands(command):
    head = README.read_text().splitlines()[:30]
    assert any(line.lstrip().startswith(command) for line in head), f"`{command}` is not in README.md's first 30 lines"


def test_readme_keeps_the_comparison_markers():
    """scripts/update_readme.py (make readme) rewrites the block between them."""
    text = README.read_text()
    assert text.count("<!-- comparison:begin -->") == 1 and text.count("<!-- comparison:end -->") == 1


@pytest.mark.parametrize("name", list(SUBCOMMANDS))
def test_cli_reference_names_every_subcommand_and_its_options(name):
    page = pages()["reference/cli.md"]
    assert f"## `mobman {name}`" in page
    section = page.split(f"## `mobman {name}`", 1)[1].split("\n## ", 1)[0]
    for action in SUBCOMMANDS[name]._actions:
        if action.help == argparse.SUPPRESS:
            continue
        for flag in action.option_strings:
            assert flag in section, f"`mobman {name} {flag}` is missing from the CLI reference"


def test_scenario_reference_names_every_key():
    """Every field of the scenario's dataclasses, which are what the loader validates against (the fault kinds' keys:
    the next test)."""
    import dataclasses
    import typing

    from mobman_mj import scenario as scn
    from mobman_mj.hardware import ActuatorsSpec, MotorSpec

    page = pages()["reference/scenario.md"]
    todo = [scn.Scenario]
    while todo:
        cls = todo.pop()
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if f.name == "source":
                continue
            assert f"| `{f.name}` |" in page, f"{cls.__name__}.{f.name} is missing from the scenario reference"
            tp = hints[f.name]
            inner = typing.get_args(tp)[0] if typing.get_origin(tp) is tuple and typing.get_args(tp) else tp
            if inner is ActuatorsSpec:  # [actuators] and [actuators.<joint>] hold a motor's keys
                inner = MotorSpec
            if dataclasses.is_dataclass(inner) and not issubclass(inner, faults.Fault):  # faults: their own page
                todo.append(inner)


def test_gains_and_faults_references_name_every_key():
    gains = pages()["reference/gains.md"]
    external = controllers.registry.entry_point_laws()
    for name, law in controllers.registered().items():
        if name in external:
            continue
        section = gains.split(f"## `{name}`", 1)[1].split("\n## ", 1)[0]
        for key in law.Gains.keys():
            assert f"| `{key}` |" in section, f"gains.{name}.{key} is missing from the gains reference"
    kinds = pages()["reference/faults.md"]
    for kind, cls in faults.KINDS.items():
        section = kinds.split(f"## `{kind}`", 1)[1].split("\n## ", 1)[0]
        for key in cls.keys():
            assert re.search(rf"^{key}\b|kind = ", section, re.M), f"faults {kind}.{key} is missing"


def test_generated_pages_name_no_machine_path():
    for path, text in pages().items():
        assert str(ROOT) not in text, f"{path} names this machine's checkout"
        assert "site-packages" not in text, f"{path} names an installed package's folder"
