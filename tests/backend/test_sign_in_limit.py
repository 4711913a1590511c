"""The sign-in limit holds under concurrency and is keyed on the real client: proxy headers
count only from the proxies named in ``--forwarded-allow-ips``. On a real
`synergyfit serve`, whose uvicorn is what reads those headers."""

from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest

from backend.local.localserver import LocalServer
from tests.helpers import ADMIN_EMAIL, sqlite_copy

ATTEMPTS = 5  # the default `sign_in_attempts`


def wrong_sign_ins(url: str, count: int, forwarded_for=lambda i: None) -> list[int]:
    """`count` wrong passwords at once; each request's status."""

    def attempt(i: int) -> int:
        headers = {"X-Forwarded-For": forwarded_for(i)} if forwarded_for(i) else {}
        form = {"username": ADMIN_EMAIL, "password": f"guess {i}"}
        answer = httpx.post(f"{url}/api/auth/token", data=form, headers=headers, timeout=60)
        return answer.status_code

    with ThreadPoolExecutor(count) as pool:
        return list(pool.map(attempt, range(count)))


@pytest.fixture
def server(tmp_path, monkeypatch, request, migrated_sqlite):
    monkeypatch.setenv("SYNERGYFIT_FORWARDED_ALLOW_IPS", getattr(request, "param", ""))
    sqlite_copy(migrated_sqlite, tmp_path)
    server = LocalServer(tmp_path).start()
    yield server
    server.stop()


def test_fifty_concurrent_guesses_get_five_checks_and_a_forged_forwarded_for_no_more(server):
    statuses = wrong_sign_ins(server.url, 50)
    assert statuses.count(401) == ATTEMPTS
    assert statuses.count(429) == 50 - ATTEMPTS
    forged = wrong_sign_ins(server.url, 20, forwarded_for=lambda i: f"203.0.113.{i}")
    assert forged == [429] * 20


@pytest.mark.parametrize("server", ["127.0.0.1"], indirect=True)
def test_behind_a_named_proxy_each_forwarded_client_has_its_own_limit(server):
    wrong_sign_ins(server.url, ATTEMPTS, forwarded_for=lambda i: "203.0.113.7")
    assert wrong_sign_ins(server.url, 1, forwarded_for=lambda i: "203.0.113.7") == [429]
    assert wrong_sign_ins(server.url, 1, forwarded_for=lambda i: "203.0.113.8") == [401]
