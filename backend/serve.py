"""`synergyfit serve`: the service under uvicorn, settings from flags and the environment."""

import argparse
import copy
import logging
import re
from typing import Any

import uvicorn
from uvicorn.config import LOGGING_CONFIG

from backend.settings import Settings


class RedactTokens(logging.Filter):
    """No token reaches a log, whichever logger writes the line: the service takes tokens
    from headers only (replay links excepted: ``?link=``), but a client may still put one in a
    URL under any name or in a path, or an error may quote a header (``Bearer …``). Tokens are
    found by their shape, whatever carries them: a JWT, or a run of 20 or more URL-safe
    characters with both letters and digits (every token and key the service issues is one).
    Set on every handler, so it sees the records of every logger (uvicorn's access and error
    logs, ours, libraries')."""

    _token = re.compile(
        r"((?:token|access_token|link)=|[Bb]earer[ .])[^&\s\"',]+"
        r"|eyJ[\w-]*\.[\w-]+\.[\w-]*"
        r"|(?<![\w-])(?=[\w-]*[0-9])(?=[\w-]*[A-Za-z])[A-Za-z0-9_-]{20,}(?![\w-])"
    )

    def filter(self, record: logging.LogRecord) -> bool:
        # Message and arguments each, keeping the arguments' shape: uvicorn's access
        # formatter unpacks them.
        record.msg = self._redact(record.msg)
        if isinstance(record.args, tuple):
            record.args = tuple(map(self._redact, record.args))
        elif isinstance(record.args, dict):
            record.args = {k: self._redact(v) for k, v in record.args.items()}
        return True

    def _redact(self, value: object) -> object:
        if isinstance(value, int | float):
            return value
        text = str(value)
        redacted = self._token.sub(r"\1[redacted]", text)
        return value if redacted == text else redacted


def log_config() -> dict[str, Any]:
    """uvicorn's logging set-up with `RedactTokens` on each of its handlers."""
    config = copy.deepcopy(LOGGING_CONFIG)
    config["filters"] = {"redact_tokens": {"()": RedactTokens}}
    for handler in config["handlers"].values():
        handler["filters"] = ["redact_tokens"]
    return config


def serve(args: argparse.Namespace) -> int:
    from backend.app import create_app

    given = (
        ("host", args.host),
        ("port", args.port),
        ("database_url", args.database_url),
        ("forwarded_allow_ips", args.forwarded_allow_ips),
    )
    overrides = {k: v for k, v in given if v is not None}
    if args.demo:
        overrides["demo"] = True
    settings = Settings(**overrides)
    logging.basicConfig(level=settings.log_level)
    for handler in logging.getLogger().handlers:
        handler.addFilter(RedactTokens())
    uvicorn.run(
        create_app(settings),
        host=settings.host,
        port=settings.port,
        ws_ping_interval=10,
        ws_ping_timeout=10,
        log_config=log_config(),
        # Proxy headers only from the proxies named; from anyone else they are ignored, so a
        # client cannot pick the address its sign-in attempts are counted against.
        proxy_headers=bool(settings.forwarded_allow_ips),
        forwarded_allow_ips=settings.forwarded_allow_ips or None,
    )
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", help="default $SYNERGYFIT_HOST or 127.0.0.1")
    parser.add_argument("--port", type=int, help="default $SYNERGYFIT_PORT or 8000")
    parser.add_argument("--database-url", help="default $SYNERGYFIT_DATABASE_URL or SQLite")
    parser.add_argument(
        "--forwarded-allow-ips",
        help="proxies whose X-Forwarded-For is trusted (default $SYNERGYFIT_FORWARDED_ALLOW_IPS"
        " or none)",
    )
    parser.add_argument(
        "--demo",
        action="store_true",
        help="create a demo clinician, patient and running simulated session",
    )
    parser.set_defaults(handler=serve)
