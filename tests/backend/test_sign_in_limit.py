"""The sign-in limit holds under concurrency, across processes (counted in the database), and
is keyed on the real client: proxy headers count only from the proxies named in
``--forwarded-allow-ips``; a browser that signed the clinician in before is counted on its own,
so strangers' guesses do not lock it out. On a real `synergyfit serve`, whose uvicorn is what
reads those headers."""

from concurrent.futures import ThreadPoolExecutor

import httpx
import pytest

from backend.local.localserver import LocalServer
from tests.helpers import ADMIN_EMAIL, ADMIN_PASSWORD, sqlite_copy

ATTEMPTS = 5  # the default `sign_in_attempts`
ADDRESS_ATTEMPTS = 8  # more than ATTEMPTS: an address's limit is not an account's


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


def test_every_process_counts_the_same_attempts(two_servers):
    first, second = two_servers
    assert wrong_sign_ins(first.url, ATTEMPTS) == [401] * ATTEMPTS
    assert wrong_sign_ins(second.url, 1) == [429]


def test_a_browser_that_signed_in_before_gets_through_while_strangers_are_throttled(server):
    with httpx.Client(base_url=server.url, timeout=60) as known:
        right = {"username": ADMIN_EMAIL, "password": ADMIN_PASSWORD}
        first = known.post("/api/auth/token", data=right)
        assert first.status_code == 200
        cookie = first.headers["set-cookie"].lower()
        assert "httponly" in cookie and "samesite=strict" in cookie and "path=/api/auth" in cookie
        # Strangers from the very same address spend the account's attempts ...
        assert wrong_sign_ins(server.url, ATTEMPTS + 3).count(429) == 3
        # ... and the clinician's own browser still signs in,
        assert known.post("/api/auth/token", data=right).status_code == 200
        # while its own wrong guesses count against it alone.
        wrong = {"username": ADMIN_EMAIL, "password": "not it"}
        answers = [known.post("/api/auth/token", data=wrong).status_code for _ in range(6)]
        assert answers == [401] * ATTEMPTS + [429]
        assert known.post("/api/auth/token", data=right).status_code == 429
    assert wrong_sign_ins(server.url, 1) == [429]  # the strangers' limit did not move


def test_a_forged_device_cookie_is_a_stranger(server):
    wrong_sign_ins(server.url, ATTEMPTS)
    forged = {"synergyfit_device": "a" * 43}
    right = {"username": ADMIN_EMAIL, "password": ADMIN_PASSWORD}
    answer = httpx.post(f"{server.url}/api/auth/token", data=right, cookies=forged, timeout=60)
    assert answer.status_code == 429


@pytest.fixture
def settings(settings):
    """The in-process app's settings with an address limit of 8 (50 by default): each attempt
    is an argon2 hash, an unknown email's too, and 2 x 51 of them took half a minute."""
    return settings.model_copy(update={"sign_in_address_attempts": ADDRESS_ATTEMPTS})


def test_one_address_guessing_many_emails_is_throttled_too(client, settings):
    limit = settings.sign_in_address_attempts
    for k in range(limit):
        form = {"username": f"nobody-{k}@clinic.example", "password": "guess"}
        assert client.post("/api/auth/token", data=form).status_code == 401
    form = {"username": "one-more@clinic.example", "password": "guess"}
    refused = client.post("/api/auth/token", data=form)
    assert refused.status_code == 429 and refused.json()["code"] == "too-many-sign-ins"
    assert 1 <= int(refused.headers["retry-after"]) <= settings.sign_in_window_s + 1


def test_signing_in_spends_none_of_the_addresss_attempts(client, settings):
    right = {"username": ADMIN_EMAIL, "password": ADMIN_PASSWORD}
    for _ in range(settings.sign_in_address_attempts + 1):
        client.cookies.clear()  # each time a browser of its own: a stranger to the account
        assert client.post("/api/auth/token", data=right).status_code == 200
