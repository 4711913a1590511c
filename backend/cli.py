"""The `synergyfit` command: one entry point, a subcommand per feature.

Each subcommand lives next to the code it drives and registers its own arguments with
`add_arguments(parser)`. Only the chosen subcommand's module is imported, so a quick command
(``device``, ``--help``) does not pay for the others' imports (matplotlib, alembic, viser).
"""

import argparse
import importlib
import sys
from collections.abc import Sequence

SUBCOMMANDS = {
    "serve": ("backend.serve", "run the SynergyFit service"),
    "device": ("backend.clients.device", "the reference connected device"),
    "lsl-bridge": ("backend.clients.lsl_bridge", "a connected session over Lab Streaming Layer"),
    "report": ("backend.views.reports.cli", "a session's or patient's PDF"),
    "export-fhir": ("backend.views.fhir.cli", "a patient's record as a FHIR R4 Bundle"),
    "db": ("storage.cli", "database migrations"),
    "clinic": ("backend.clinic", "add a clinic and its first admin"),
    "benchmark": ("personalizer.benchmark.cli", "closed-loop sessions on simulated patients"),
    "kinematic": ("personalizer.kinematic_map", "the kinematic patient's θ → score map, sessions"),
    "analyse": ("backend.views.analyse", "what SynergyFit makes of a session recorded elsewhere"),
    "loadtest": ("backend.clients.loadtest", "concurrent devices on a server"),
}


def build_parser(chosen: str | None = None) -> argparse.ArgumentParser:
    """The parser; with `chosen`, that subcommand's own arguments too."""
    parser = argparse.ArgumentParser(prog="synergyfit", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for name, (module, summary) in SUBCOMMANDS.items():
        subparser = commands.add_parser(name, help=summary, description=summary)
        if name == chosen:
            importlib.import_module(module).add_arguments(subparser)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    chosen = next((a for a in argv if not a.startswith("-")), None)
    args = build_parser(chosen).parse_args(argv)
    return args.handler(args)
