"""The ``wbt`` subcommand table: every listed module is there and complete, and a missing one
stops ``wbt`` with one line naming it (it used to be skipped in silence, so a broken install
looked like a command that never existed)."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

import wbt_ros.cli as cli


def test_every_listed_subcommand_module_is_complete_and_every_cmd_module_is_listed(capsys):
    on_disk = {p.stem for p in Path(cli.__file__).parent.glob("*_cmd.py")}
    assert on_disk == set(cli.COMMANDS.values()), "a *_cmd.py module is missing from cli.COMMANDS or vice versa"
    for name, module_name in cli.COMMANDS.items():
        module = importlib.import_module(f"wbt_ros.cli.{module_name}")
        assert module.HELP and callable(module.add_arguments) and callable(module.run), name
    parser = cli.build_parser()
    for name in cli.COMMANDS:
        with pytest.raises(SystemExit) as done:
            parser.parse_args([name, "--help"])
        assert done.value.code == 0 and f"usage: wbt {name}" in capsys.readouterr().out, name


def test_a_missing_subcommand_module_stops_wbt_with_one_line(monkeypatch, capsys):
    monkeypatch.setitem(cli.COMMANDS, "ghost", "ghost_cmd")
    with pytest.raises(cli.MissingSubcommand, match=r"subcommand 'ghost': module wbt_ros\.cli\.ghost_cmd is missing"):
        cli.build_parser()
    assert cli.main(["model", "--help"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("wbt: error: subcommand 'ghost'"), err


def test_an_incomplete_subcommand_module_is_named(monkeypatch, tmp_path):
    (tmp_path / "half_cmd.py").write_text('HELP = "half"\n\ndef add_arguments(p):\n    pass\n')
    monkeypatch.setattr(cli, "__path__", [*cli.__path__, str(tmp_path)])
    monkeypatch.setitem(cli.COMMANDS, "half", "half_cmd")
    try:
        with pytest.raises(cli.MissingSubcommand, match=r"wbt_ros\.cli\.half_cmd lacks run"):
            cli.build_parser()
    finally:
        import sys

        sys.modules.pop("wbt_ros.cli.half_cmd", None)


def test_a_subcommand_whose_own_import_fails_raises_that_error(monkeypatch, tmp_path):
    """A missing dependency inside a present module is not mistaken for a missing module."""
    (tmp_path / "needs_cmd.py").write_text("import wbt_no_such_dependency_xyz\n")
    monkeypatch.setattr(cli, "__path__", [*cli.__path__, str(tmp_path)])
    monkeypatch.setitem(cli.COMMANDS, "needs", "needs_cmd")
    with pytest.raises(ModuleNotFoundError) as info:
        cli.build_parser()
    assert info.value.name == "wbt_no_such_dependency_xyz"
