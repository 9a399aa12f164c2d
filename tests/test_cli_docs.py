"""``docs/cli.md`` against the ``wbt`` parser: every subcommand has its section (``## `wbt NAME```)
and its row in the overview table, every nested subcommand (``wbt node param set``) is named in
its section, and the section's options table lists exactly the options and arguments the parser
accepts -- no more, no fewer -- each row saying the argument's ``--help`` text.  The parser is
the reference; fix the page a test names.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from wbt_ros.cli import COMMANDS, build_parser

REPO = Path(__file__).resolve().parents[1]
CLI_DOC = REPO / "docs" / "cli.md"
_SECTION = re.compile(r"^## `wbt ([\w-]+)`\s*$")
_CELL_SPLIT = re.compile(r"(?<!\\)\|")


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    return next((a.choices for a in parser._actions if isinstance(a, argparse._SubParsersAction)), {})


def _help(action: argparse.Action) -> str:
    """The --help text of an argument, as a table cell would show it."""
    return (action.help or "").replace("%(default)s", str(action.default)).replace("|", "\\|")


def _walk(parser: argparse.ArgumentParser, path: str):
    """(nested command paths below ``path``, option string -> help, positional name -> help)."""
    paths: list[str] = []
    options: dict[str, str] = {}
    positionals: dict[str, str] = {}
    for action in parser._actions:
        if isinstance(action, (argparse._HelpAction, argparse._SubParsersAction)):
            continue
        if action.option_strings:
            options.update(dict.fromkeys(action.option_strings, _help(action)))
        else:
            positionals[action.metavar or action.dest.upper()] = _help(action)
    for name, sub in _subparsers(parser).items():
        sub_paths, sub_options, sub_positionals = _walk(sub, f"{path} {name}")
        paths += [f"{path} {name}", *sub_paths]
        options = {**sub_options, **options}
        positionals = {**sub_positionals, **positionals}
    return paths, options, positionals


def _sections() -> dict[str, list[str]]:
    sections: dict[str, list[str]] = {}
    current = None
    for line in CLI_DOC.read_text(encoding="utf-8").splitlines():
        m = _SECTION.match(line)
        if m:
            assert m.group(1) not in sections, f"docs/cli.md: section `wbt {m.group(1)}` twice"
            current = sections.setdefault(m.group(1), [])
        elif line.startswith("## "):
            current = None
        elif current is not None:
            current.append(line)
    return sections


def _option_cells(lines: list[str]) -> tuple[dict[str, str], dict[str, str]]:
    """(option string -> meaning cell, positional name -> meaning cell) of a section's options table."""
    options: dict[str, str] = {}
    positionals: dict[str, str] = {}
    inside = False
    for line in lines:
        if line.strip() == "| option | meaning |":
            inside = True
            continue
        if inside and not line.startswith("|"):
            inside = False
        if not inside or set(line) <= set("|-: "):
            continue
        first, *rest = _CELL_SPLIT.split(line.strip().strip("|"))
        meaning = " ".join("|".join(rest).split())
        for name in re.findall(r"`([^`]+)`", first):
            name = name.replace("\\|", "|")
            (options if name.startswith("-") else positionals)[name] = meaning
    return options, positionals


def test_every_subcommand_has_a_section_and_no_section_is_not_a_subcommand():
    documented = set(_sections())
    assert documented == set(COMMANDS), (
        f"docs/cli.md sections: missing {sorted(set(COMMANDS) - documented)}, "
        f"not subcommands {sorted(documented - set(COMMANDS))}"
    )


def test_the_overview_table_names_every_subcommand_and_only_those():
    text = CLI_DOC.read_text(encoding="utf-8")
    named = set(re.findall(r"^\| `wbt ([\w-]+)", text, flags=re.M))
    assert named == set(COMMANDS), (
        f"docs/cli.md overview table: missing {sorted(set(COMMANDS) - named)}, unknown {sorted(named - set(COMMANDS))}"
    )


def test_each_section_names_its_nested_commands_and_lists_exactly_its_options_with_their_help():
    subcommands = _subparsers(build_parser())
    sections = _sections()
    problems = []
    for name in COMMANDS:
        paths, options, positionals = _walk(subcommands[name], f"wbt {name}")
        lines = sections.get(name, [])
        body = "\n".join(lines)
        problems += [
            f"`wbt {name}`: nested subcommand `{p}` not named"
            for p in paths
            if not re.search(re.escape(f"`{p}") + r"[` ]", body)
        ]
        doc_options, doc_positionals = _option_cells(lines)
        problems += [
            f"`wbt {name}`: option {o} not in its options table; add the row | `{o}` | {options[o]} |"
            for o in sorted(set(options) - set(doc_options))
        ]
        problems += [
            f"`wbt {name}`: documents {o}, which it does not accept" for o in sorted(set(doc_options) - set(options))
        ]
        problems += [
            f"`wbt {name}`: argument {p} not in its options table; add the row | `{p}` | {positionals[p]} |"
            for p in sorted(set(positionals) - set(doc_positionals))
        ]
        problems += [
            f"`wbt {name}`: documents argument {p}, which it does not take"
            for p in sorted(set(doc_positionals) - set(positionals))
        ]
        for documented, accepted in ((doc_options, options), (doc_positionals, positionals)):
            problems += [
                f"`wbt {name}`: the row of {arg} does not say its --help text {accepted[arg]!r}"
                for arg in sorted(set(documented) & set(accepted))
                if " ".join(accepted[arg].split()) not in documented[arg]
            ]
    assert not problems, "docs/cli.md vs the wbt parser:\n" + "\n".join(problems)
