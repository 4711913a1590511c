"""`synergyfit db ...`: apply or write migrations by hand (the service applies them at start)."""

import argparse
import os

from storage.db import DEFAULT_DATABASE_URL, make_engine
from storage.migrate import revision, upgrade

DATABASE_URL_VARIABLE = "SYNERGYFIT_DATABASE_URL"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    commands = parser.add_subparsers(dest="db_command", required=True)
    for name, handler, help_text in (
        ("upgrade", _upgrade, "apply every pending migration"),
        ("revision", _revision, "write a migration from the difference models - database"),
    ):
        command = commands.add_parser(name, help=help_text)
        command.add_argument(
            "--database-url",
            default=os.environ.get(DATABASE_URL_VARIABLE, DEFAULT_DATABASE_URL),
            help=f"SQLAlchemy URL (default: ${DATABASE_URL_VARIABLE}, else %(default)s)",
        )
        command.set_defaults(handler=handler)
    commands.choices["revision"].add_argument("-m", "--message", required=True)


def _upgrade(args: argparse.Namespace) -> int:
    engine = make_engine(args.database_url)
    try:
        upgrade(engine)
    finally:
        engine.dispose()
    return 0


def _revision(args: argparse.Namespace) -> int:
    engine = make_engine(args.database_url)
    try:
        revision(engine, args.message)
    finally:
        engine.dispose()
    return 0
