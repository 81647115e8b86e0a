"""``vrc``: the platform's single console command.

The CLI is a thin layer: every subcommand lives in its own module under :mod:`vrc.commands`
and calls the library. Errors a user can fix (bad input files, missing stimuli, ...) are printed
as one clean line and exit with status 2; anything else is a bug and keeps its traceback.
"""
from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

import vrc.commands as _commands

GROUP_HELP = {
    "logs": "inspect rcssserver game logs (.rcg, .rcg.gz)",
    "stimuli": "select attack sequences, animate, render and verify stimulus sets",
    "session": "run a PsychoPy session with a participant (or a simulated one)",
    "bench": "benchmarks that print speed figures",
    "study": "study files: the conditions, clips and session settings of a study (docs/study.md)",
    "online": "the study online: a jsPsych site, its data server, its benchmark (docs/online.md)",
}


def _user_error_types() -> tuple[type[BaseException], ...]:
    """Exception classes that mean 'bad input', collected from the packages that exist."""
    types: list[type[BaseException]] = [FileNotFoundError, PermissionError, IsADirectoryError]
    for mod, name in (("formats.errors", "FormatError"), ("stimuli.errors", "StimuliError"),
                      ("experiment.errors", "SessionError"), ("analysis.errors", "AnalysisError")):
        try:
            types.append(getattr(importlib.import_module(mod), name))
        except (ImportError, AttributeError):
            pass
    return tuple(types)


def _command_modules():
    for info in sorted(pkgutil.iter_modules(_commands.__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        yield importlib.import_module(f"vrc.commands.{info.name}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="vrc",
        description="Virtual RoboCup experiment platform: rcssserver game logs -> 3D stimulus "
                    "clips -> PsychoPy sessions -> statistics report.",
        epilog="Run 'vrc COMMAND --help' for the options of a command.")
    top = parser.add_subparsers(dest="command", metavar="COMMAND")
    groups: dict[str, argparse._SubParsersAction] = {}
    for mod in _command_modules():
        group = getattr(mod, "GROUP", None)
        if group is None:
            sub = top.add_parser(mod.NAME, help=mod.HELP, description=getattr(mod, "DESCRIPTION", mod.HELP),
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
        else:
            if group not in groups:
                gp = top.add_parser(group, help=GROUP_HELP.get(group, group),
                                    description=GROUP_HELP.get(group, group))
                groups[group] = gp.add_subparsers(dest="subcommand", metavar="SUBCOMMAND", required=True)
            sub = groups[group].add_parser(mod.NAME, help=mod.HELP,
                                           description=getattr(mod, "DESCRIPTION", mod.HELP),
                                           formatter_class=argparse.RawDescriptionHelpFormatter)
        mod.add_arguments(sub)
        sub.set_defaults(_run=mod.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not hasattr(args, "_run"):
        parser.print_help()
        return 0
    try:
        return int(args._run(args) or 0)
    except _user_error_types() as exc:
        print(f"vrc: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vrc: interrupted", file=sys.stderr)
        return 130
