"""Fixtures shared by the storage and service tests: a throw-away PostgreSQL server.

It is started once for the test session (`backend.local.localpostgres`), with one new database
per test that asks for one. When it cannot start, its tests skip on a developer's machine but
fail under CI=true.
"""

import os
from collections.abc import Iterator

import pytest

from backend.local.localpostgres import PostgresServer


@pytest.fixture(scope="session")
def postgres_server() -> Iterator[PostgresServer]:
    server = None
    try:
        server = PostgresServer()
        server.start()
    except Exception as error:
        if server is not None:
            server.stop()
        if os.environ.get("CI") == "true":
            pytest.fail(f"PostgreSQL could not be started: {error}", pytrace=False)
        pytest.skip(f"PostgreSQL could not be started: {error}")
    yield server
    server.stop()
