"""The documentation's reference pages, generated from the declarations that the code itself uses: the command line
from ``mobman_mj.cli.build_parser()``, the scenario keys from ``mobman_mj.scenario``'s dataclasses (types and
defaults as the loader checks them), the bounds from ``mobman_mj.limits``, each law's gains from its ``Gains``
dataclass (``Gains.describe()``), the fault kinds from ``mobman_mj.faults.KINDS`` and the sweep file's keys from
``mobman_mj.sweep.spec``. Nothing here is typed twice: a new option, key, gain or subcommand appears in the pages
with no edit here.

The mkdocs hook ``docs/hooks.py`` adds these pages to the site at build time (``make docs``); they are never
committed. To read them without mkdocs:

    python scripts/gen_docs.py [DIR]     # writes DIR/reference/*.md (default: print the CLI page)
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import io
import math
import re
import sys
import textwrap
import tokenize
import typing
from pathlib import Path

#: the generated pages: path under the docs folder -> the function that returns its Markdown (their titles in the
#: site's navigation: mkdocs.yml)
PAGES: dict[str, str] = {
    "reference/cli.md": "cli_reference",
    "reference/scenario.md": "scenario_reference",
    "reference/gains.md": "gains_reference",
    "reference/faults.md": "faults_reference",
    "reference/sweep.md": "sweep_reference",
    "reference/robot.md": "robot_reference",
}

_GENERATED = "<!-- generated at build time by scripts/gen_docs.py from {source}; edit the source, not this page -->\n\n"


def _cell(text: object) -> str:
    """``text`` fit for one cell of a Markdown table."""
    return str(text).replace("|", "\\|").replace("\n", " ").strip()


def _code(text: object) -> str:
    """``text`` as inline code in a table cell (a backtick inside is doubled around)."""
    s = str(text)
    return f"`` {s} ``" if "`" in s else f"`{s}`"


def _rst(text: str) -> str:
    """reStructuredText's double backticks as Markdown's single ones."""
    return text.replace("``", "`").strip()


def _literal_block(doc: str) -> tuple[str, str, str]:
    """A docstring's text before its ``::`` literal block, the block (dedented) and the text after it."""
    intro, _, rest = doc.partition("::")
    lines = rest.split("\n")
    n = 0
    while n < len(lines) and (not lines[n].strip() or lines[n].startswith((" ", "\t"))):
        n += 1
    return intro.strip(), textwrap.dedent("\n".join(lines[:n])).strip("\n"), "\n".join(lines[n:]).strip()


def _docstring(obj: object) -> str:
    return _rst(inspect.cleandoc(obj.__doc__ or "")) if obj is not None else ""


# --- the command line ----------------------------------------------------------------------------------------------
def subcommands(parser: argparse.ArgumentParser | None = None) -> dict[str, argparse.ArgumentParser]:
    """The subcommands of ``mobman`` (``cli.build_parser()``), by name, in the parser's order."""
    if parser is None:
        from mobman_mj.cli import build_parser

        parser = build_parser()
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


def _sub_help(parser: argparse.ArgumentParser) -> dict[str, str]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return {a.dest: a.help or "" for a in action._choices_actions}
    return {}


def _arguments_table(parser: argparse.ArgumentParser) -> list[str]:
    formatter = parser._get_formatter()
    rows = []
    for action in parser._actions:
        if action.help == argparse.SUPPRESS or isinstance(action, argparse._SubParsersAction):
            continue
        if action.option_strings:
            name = ", ".join(action.option_strings)
            if action.nargs != 0:
                name += " " + formatter._format_args(action, formatter._get_default_metavar_for_optional(action))
        else:
            name = formatter._format_args(action, formatter._get_default_metavar_for_positional(action))
        help_text = formatter._expand_help(action) if action.help else ""
        if action.choices is not None and not isinstance(action.choices, dict):
            help_text += f" (one of: {', '.join(map(str, action.choices))})"
        default = action.default
        shown = (
            ""
            if default in (None, False, argparse.SUPPRESS) or action.nargs == 0 or isinstance(default, bool)
            else _code(default)
        )
        rows.append(f"| {_code(name)} | {_cell(help_text)} | {shown} |")
    if not rows:
        return []
    return ["| argument | meaning | default |", "|---|---|---|", *rows, ""]


def _usage(parser: argparse.ArgumentParser) -> str:
    return parser.format_usage().removeprefix("usage: ").strip()


def cli_reference() -> str:
    """Every subcommand of ``mobman``: usage, description and each argument with its help and default."""
    from mobman_mj.cli import build_parser

    top = build_parser()
    out = [_GENERATED.format(source="mobman_mj/cli.py's build_parser()"), "# Command line: `mobman`\n"]
    out += [top.description or "", "", "```", _usage(top), "```", ""]
    out += _arguments_table(top)
    helps = _sub_help(top)
    out += ["| command | what |", "|---|---|"]
    out += [f"| [`{name}`](#mobman-{name}) | {_cell(helps.get(name, ''))} |" for name in subcommands(top)]
    out.append("")
    for name, sub in subcommands(top).items():
        out += [f"## `mobman {name}` {{#mobman-{name}}}", ""]
        if helps.get(name):
            out += [f"*{_cell(helps[name])}*", ""]
        out += ["```", _usage(sub), "```", ""]
        if sub.description:
            out += [textwrap.dedent(sub.description).strip(), ""]
        out += _arguments_table(sub)
        if sub.epilog:
            out += ["```", textwrap.dedent(sub.epilog).strip(), "```", ""]
    return "\n".join(out).rstrip() + "\n"


# --- the scenario file ---------------------------------------------------------------------------------------------
def _field_comments(cls: type) -> dict[str, str]:
    """The comment at the end of each field's line in ``cls``'s source (``x: float = 0.0  # what``)."""
    try:
        source = textwrap.dedent(inspect.getsource(cls))
    except (OSError, TypeError):
        return {}
    out: dict[str, str] = {}
    line_field: dict[int, str] = {}
    for i, line in enumerate(source.splitlines(), 1):
        m = re.match(r"\s+([a-z_][a-z0-9_]*)\s*:", line)
        if m:
            line_field[i] = m.group(1)
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT and tok.start[0] in line_field:
            text = tok.string.lstrip("#").strip()
            if not text.startswith("fmt:"):
                out[line_field[tok.start[0]]] = text
    return out


def _default_text(f: dataclasses.Field) -> str:
    if f.default is not dataclasses.MISSING:
        v = f.default
    elif f.default_factory is not dataclasses.MISSING:
        v = f.default_factory()
    else:
        return "required"
    if dataclasses.is_dataclass(v):
        return "(the table's defaults)"
    if isinstance(v, bool):
        return _code("true" if v else "false")
    if isinstance(v, float) and math.isinf(v):
        return _code("inf")
    if isinstance(v, str):
        return _code(f'"{v}"')
    if isinstance(v, tuple):
        return _code(list(v))
    if isinstance(v, dict):
        return _code("{}")
    return _code(v)


def _table_rows(cls: type, notes: dict[str, str]) -> list[str]:
    from mobman_mj import scenario as scn

    hints = typing.get_type_hints(cls)
    comments = _field_comments(cls)
    rows = ["| key | type | default | note |", "|---|---|---|---|"]
    for f in dataclasses.fields(cls):
        if f.name == "source":
            continue
        tp = hints[f.name]
        note = notes.get(f.name) or comments.get(f.name, "")
        rows.append(f"| `{f.name}` | {_cell(scn._type_name(tp))} | {_default_text(f)} | {_cell(_rst(note))} |")
    return rows


def _limits_table() -> list[str]:
    """The bounds of ``mobman_mj.limits``, each with the ``#:`` comment above it."""
    from mobman_mj import limits

    lines = inspect.getsource(limits).splitlines()
    rows = ["| bound | value | why |", "|---|---|---|"]
    comment = ""
    for line in lines:
        if line.startswith("#:"):
            comment = line[2:].strip()
            continue
        m = re.match(r"([A-Z][A-Z0-9_]*)\s*=", line)
        if m:
            v = getattr(limits, m.group(1))
            rows.append(f"| `{m.group(1)}` | `{v if isinstance(v, int) else format(v, 'g')}` | {_cell(comment)} |")
    return rows


def scenario_reference() -> str:
    """The keys of a scenario file: the top level and each table, from ``scenario.py``'s dataclasses."""
    from mobman_mj import scenario as scn

    hints = typing.get_type_hints(scn.Scenario)
    fields = dataclasses.fields(scn.Scenario)
    tables = {f.name: hints[f.name] for f in fields if dataclasses.is_dataclass(hints[f.name])}
    top_notes = {name: f"the [`[{name}]`](#{name}) table" for name in tables}
    top_notes["gains"] = "`[gains.<law>]`: a law's gains by key, see [Gains](gains.md)"
    top_notes["faults"] = "`[[faults]]` entries, see [Fault kinds](faults.md)"
    _, example, after = _literal_block(_docstring(scn))
    out = [_GENERATED.format(source="mobman_mj/scenario.py's dataclasses and mobman_mj/limits.py")]
    out += ["# Scenario keys", ""]
    out += [
        "Every key of a scenario file, as the loader (`mobman_mj.scenario.from_dict`) checks it: an unknown key, a "
        "wrong type or an out-of-range value is bad input (exit status 2) naming the dotted field. "
        "A per-coordinate list left out (default `[]`) means the default its note gives, for every coordinate of zeta. "
        "How to write one: [Writing a scenario file](../scenario-files.md).",
        "",
        "## Overview (`mobman_mj/scenario.py`)",
        "",
        "```toml",
        example,
        "```",
        "",
        _rst(after),
        "",
        "## Top level",
        "",
        *_table_rows(scn.Scenario, top_notes),
        "",
    ]
    from mobman_mj.hardware import ActuatorsSpec, MotorSpec

    for name, cls in tables.items():
        out += [f"## `[{name}]` {{#{name}}}", "", _docstring(cls), ""]
        if cls is ActuatorsSpec:  # its tables' keys are a motor's: [actuators] and [actuators.<joint>]
            cls = MotorSpec
            out += [_docstring(cls), ""]
        out += _table_rows(cls, {})
        out.append("")
        for f in dataclasses.fields(cls):
            sub = typing.get_type_hints(cls)[f.name]
            args = typing.get_args(sub)
            if dataclasses.is_dataclass(sub):
                out += [f"### `[{name}.{f.name}]`", "", _docstring(sub), ""]
                out += _table_rows(sub, {})
                out.append("")
            if typing.get_origin(sub) is tuple and args and dataclasses.is_dataclass(args[0]):
                out += [f"### `[[{name}.{f.name}]]`", "", _docstring(args[0]), ""]
                out += _table_rows(args[0], {})
                out.append("")
    out += ["## Bounds (`mobman_mj/limits.py`)", "", *_limits_table(), ""]
    return "\n".join(out).rstrip() + "\n"


# --- gains and fault kinds -----------------------------------------------------------------------------------------
def gains_reference() -> str:
    """Each registered law's ``[gains.<law>]`` keys, from its ``Gains`` dataclass (``Gains.describe()``)."""
    from mobman_mj import controllers
    from mobman_mj.faults.base import format_value

    out = [_GENERATED.format(source="each law's Gains dataclass (controllers/gains.py, Gains.describe())")]
    out += ["# Gains", "", _docstring(controllers.gains).split("\n\n")[0], ""]
    out += [
        "A scenario sets them in `[gains.<law>]` (or `--set gains.<law>.<key>=VALUE`); keys left out keep "
        "their defaults. A gain marked *per coordinate* is one number for every coordinate of zeta, a list "
        "with one entry each, or `{ scale_by_inertia = k }`: k times the nominal M_L's diagonal at the start, "
        "per coordinate (k in the unit of the column *scale_by_inertia*, the gain's unit divided by the "
        "inertia's: kg on a metre coordinate, kg m^2 on a radian one). `mobman list --gains` prints the same.",
        "",
    ]
    external = controllers.registry.entry_point_laws()
    for name, law in controllers.registered().items():
        if name in external:  # an installed package's law: not part of this project's documentation
            continue
        out += [f"## `{name}`", "", _cell(law.summary), ""]
        rows = law.Gains.describe()
        if not rows:
            out += ["No gains.", ""]
            continue
        out += ["| key | default | unit | range | scale_by_inertia | meaning |", "|---|---|---|---|---|---|"]
        for d in rows:
            rng = ", ".join(x for x in (d["range"], "per coordinate" if d["per_coordinate"] else "") if x)
            scaled = _cell(d["inertia_unit"]) if d["per_coordinate"] else ""
            cells = (f"`{d['key']}`", f"`{format_value(d['default'])}`", _cell(d["unit"]), _cell(rng), scaled,
                     _cell(d["doc"]))  # fmt: skip
            out.append("| " + " | ".join(cells) + " |")
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def faults_reference() -> str:
    """Each fault kind's ``[[faults]]`` keys, from its class (``Fault.describe()``)."""
    from mobman_mj import faults

    out = [_GENERATED.format(source="mobman_mj/faults (registry.KINDS, Fault.describe())")]
    out += ["# Fault kinds", ""]
    out += [
        "A scenario's `[[faults]]` entry names its `kind` and the keys below (`key  [unit, range, default]  "
        "meaning`); `mobman list --faults` prints the same. What they do to each law: [Faults](../faults.md).",
        "",
        "| kind | category | what |",
        "|---|---|---|",
    ]
    out += [f"| [`{k}`](#{k}) | {_cell(c.category)} | {_cell(c.summary)} |" for k, c in faults.KINDS.items()]
    out.append("")
    for kind, cls in faults.KINDS.items():
        out += [f"## `{kind}` {{#{kind}}}", "", f"{_cell(cls.category)}: {_cell(cls.summary)}", "", "```"]
        out += [f'kind = "{kind}"', *cls.describe(), "```", ""]
    return "\n".join(out).rstrip() + "\n"


# --- the sweep file ------------------------------------------------------------------------------------------------
def sweep_reference() -> str:
    """The keys of a sweep file, from ``mobman_mj/sweep/spec.py``."""
    from mobman_mj.sweep import spec

    intro, example, after = _literal_block(_docstring(spec))
    out = [_GENERATED.format(source="mobman_mj/sweep/spec.py")]
    out += ["# Sweep keys", "", intro.split("\n\n", 1)[-1].strip() + ":", "", "```toml", example, "```"]
    out += ["", _rst(after), ""]
    out += [
        "| what | the values the loader accepts |",
        "|---|---|",
        f"| top-level keys | {', '.join(f'`{k}`' for k in spec._TOP_KEYS)} |",
        f"| `plants` | {', '.join(f'`{p}`' for p in spec.PLANTS)} |",
        f"| `[random]` distributions | {', '.join(f'`{d}`' for d in spec.DISTRIBUTIONS)} |",
        "",
        "Keys a sweep decides itself (they cannot be set in `[set]` or swept):",
        "",
        "| key | decided by |",
        "|---|---|",
        *(f"| `{k}` | {_cell(v)} |" for k, v in spec.RESERVED.items()),
        "",
        "Every other key is a scenario key by its dotted path: [Scenario keys](scenario.md). How sweeps run: "
        "[Sweeps](../sweeps.md).",
        "",
    ]
    return "\n".join(out).rstrip() + "\n"


# --- the robot description file -----------------------------------------------------------------------------------
def robot_reference() -> str:
    """The keys of a robot description file, from ``mobman_mj/robots/description_file.py`` (``KEYS``)."""
    from mobman_mj.robots import description_file as df

    out = [_GENERATED.format(source="mobman_mj/robots/description_file.py (KEYS, SURFACE_KEYS, MJCF_KEYS)")]
    out += [
        "# Robot description keys", "",
        "A robot description file (TOML) has these keys; an unknown key is refused. How to write one, with a "
        "complete example: [Bringing your own robot](../robot-files.md). A robot written in MJCF (a file with "
        "`mjcf`, like the seed's `models/two_link.toml`) has the keys of the last table instead.", "",
    ]  # fmt: skip
    tables = (("Top level (a URDF robot)", df.KEYS, ""), ("`[surface]`", df.SURFACE_KEYS, "surface."),
              ("A robot written in MJCF", df.MJCF_KEYS, ""))  # fmt: skip
    for title, keys, prefix in tables:
        out += [f"## {title}", "", "| key | required | value | meaning |", "|---|---|---|---|"]
        out += [
            f"| `{prefix}{k}` | {'yes' if v.required else 'no'} | {_cell(v.value)} | {_cell(v.meaning)} |"
            for k, v in keys.items()
        ]
        out.append("")
    out += ["## Not read yet", "", "| key | what to do instead |", "|---|---|"]
    out += [f"| `{k}` | {_cell(v)} |" for k, v in df.NOT_YET.items()]
    return "\n".join(out).rstrip() + "\n"


def _portable(text: str) -> str:
    """``text`` with this machine's folders of the project (a default such as ``check --model``'s MJCF file) as
    paths relative to the checkout, so that the pages name no machine's folders."""
    import mobman_mj
    from mobman_mj import resources

    package = Path(mobman_mj.__file__).resolve().parent
    for folder, shown in (
        (resources.models_dir(), "models"), (resources.scenarios_dir(), "scenarios"), (package.parent, "."),
    ):  # fmt: skip
        text = text.replace(str(Path(folder).resolve()) + "/", "" if shown == "." else shown + "/")
    return text


def generate() -> dict[str, str]:
    """Every generated page: path under the docs folder -> Markdown."""
    return {path: _portable(globals()[fn]()) for path, fn in PAGES.items()}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", nargs="?", type=Path, help="write every page under DIR (default: print the CLI page)")
    args = ap.parse_args(argv)
    if args.dir is None:
        print(_portable(cli_reference()), end="")
        return 0
    for path, text in generate().items():
        p = args.dir / path
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
        print(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
