"""`synergyfit serve`: the service under uvicorn, settings from flags and the environment."""

import argparse
import logging
import os
import re

import uvicorn

from backend.settings import Settings


class RedactTokens(logging.Filter):
    """Access-log lines carry WebSocket URLs with ``?token=`` and replay links with
    ``?link=``: never let a token reach a log."""

    _token = re.compile(r"((?:token|link)=)[^&\s\"]+")

    def filter(self, record: logging.LogRecord) -> bool:
        if record.args:
            record.args = tuple(
                self._token.sub(r"\1[redacted]", a) if isinstance(a, str) else a
                for a in record.args
            )
        return True


def serve(args: argparse.Namespace) -> int:
    from backend.app import create_app

    overrides = {
        k: v
        for k, v in (("host", args.host), ("port", args.port), ("database_url", args.database_url))
        if v is not None
    }
    if args.demo:
        overrides["demo"] = True
    settings = Settings(**overrides)
    logging.basicConfig(level=os.environ.get("SYNERGYFIT_LOG_LEVEL", "INFO"))
    logging.getLogger("uvicorn.access").addFilter(RedactTokens())
    uvicorn.run(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        ws_ping_interval=10,
        ws_ping_timeout=10,
    )
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", help="default $SYNERGYFIT_HOST or 127.0.0.1")
    parser.add_argument("--port", type=int, help="default $SYNERGYFIT_PORT or 8000")
    parser.add_argument("--database-url", help="default $SYNERGYFIT_DATABASE_URL or SQLite")
    parser.add_argument(
        "--demo",
        action="store_true",
        help="create a demo clinician, patient and running simulated session",
    )
    parser.set_defaults(handler=serve)
