"""The ``wbt`` command line.  Each subcommand lives in its own module under ``wbt_ros.cli``
exposing ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``.  ``wbt --help`` imports
every subcommand module (to list them), so a module imports at its top only what is light (the
standard library, ``paths``, ``common``); numpy and the engine, pandas/pgmpy, rclpy
and mcap are imported inside the functions that use them, each group with a comment saying so.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .. import __version__

#: subcommand -> module (relative to this package)
COMMANDS = {
    "run": "run_cmd",
    "demo": "demo_cmd",
    "model": "model_cmd",
    "policy": "policy_cmd",
    "convert": "convert_cmd",
    "fit": "fit_cmd",
    "select": "select_cmd",
    "evaluate": "evaluate_cmd",
    "stats": "stats_cmd",
    "plot": "plot_cmd",
    "report": "report_cmd",
    "record": "record_cmd",
    "replay": "replay_cmd",
    "node": "node_cmd",
    "build-msgs": "build_msgs_cmd",
    "simulate": "simulate_cmd",
    "off-policy": "offpolicy_cmd",
}


class CLIError(Exception):
    """Expected failure: printed as one line 'wbt <cmd>: error: ...', exit code 2."""


class MissingSubcommand(RuntimeError):
    """A module listed in COMMANDS is absent or incomplete: a broken install or checkout."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="wbt", description=("Rider well-being/trust belief tracking and yield/unyield decision support.")
    )
    parser.add_argument("--version", action="version", version=f"wbt_ros {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, module_name in COMMANDS.items():
        try:
            module = importlib.import_module(f"{__name__}.{module_name}")
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{module_name}":
                raise
            raise MissingSubcommand(
                f"subcommand {name!r}: module {exc.name} is missing (a broken install? reinstall wbt_ros)"
            ) from None
        missing = [attr for attr in ("HELP", "add_arguments", "run") if not hasattr(module, attr)]
        if missing:
            raise MissingSubcommand(f"subcommand {name!r}: module {module.__name__} lacks {', '.join(missing)}")
        p = sub.add_parser(name, help=module.HELP, description=getattr(module, "DESCRIPTION", module.HELP))
        module.add_arguments(p)
        p.set_defaults(_run=module.run, _name=name)
    return parser


def main(argv: list[str] | None = None) -> int:
    try:
        parser = build_parser()
    except MissingSubcommand as exc:
        print(f"wbt: error: {exc}", file=sys.stderr)
        return 1
    args = parser.parse_args(argv)
    if not getattr(args, "_run", None):
        parser.print_help()
        return 2
    # imported on use: keeps numpy out of `wbt --help`
    from ..engine.checkpoint import CheckpointError
    from ..model.model_file import ModelFileError

    try:
        return int(args._run(args) or 0)
    except (CLIError, ModelFileError, CheckpointError, FileExistsError, FileNotFoundError) as exc:
        print(f"wbt {args._name}: error: {exc}", file=sys.stderr)
        return 2
    except ModuleNotFoundError as exc:  # an optional extra that this install lacks: say which
        from ..extras import missing_module_line

        line = missing_module_line(exc)
        if line is None:
            raise
        print(f"wbt {args._name}: error: {line}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"wbt {args._name}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":
    sys.exit(main())
