"""The `synergyfit` command: one entry point, a subcommand per feature.

Each subcommand lives next to the code it drives and registers its own arguments, so this
module only wires them together.
"""

import argparse
from collections.abc import Sequence

from backend import device, loadtest, serve
from backend.reports import cli as reports
from personalizer import benchmark, kinematic_map
from storage import cli as db


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="synergyfit", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    benchmark.add_arguments(
        commands.add_parser("benchmark", help="closed-loop sessions on simulated patients")
    )
    kinematic_map.add_arguments(
        commands.add_parser("kinematic", help="the kinematic patient's θ → score map, sessions")
    )
    db.add_arguments(commands.add_parser("db", help="database migrations"))
    serve.add_arguments(commands.add_parser("serve", help="run the SynergyFit service"))
    reports.add_arguments(commands.add_parser("report", help="a session's or patient's PDF"))
    device.add_arguments(commands.add_parser("device", help="the reference connected device"))
    loadtest.add_arguments(commands.add_parser("loadtest", help="concurrent devices on a server"))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return args.handler(args)
