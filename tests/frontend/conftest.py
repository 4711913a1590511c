"""Fixtures for the dashboard's browser tests: a real `synergyfit serve` on loopback with a
fresh database, Debian's Chromium driven by Playwright, and a page that fails the test on any
console error or any request that leaves loopback.

Chromium comes from Debian's packages (`scripts/ensure-chromium.sh`, run by `make test`);
Playwright's own browser download does not work here. Without it the tests skip on a
developer's machine and fail under CI=true.
"""

import os
import re
import socket
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import urlsplit

import httpx
import pytest

from tests.browser import CHROMIUM, launch

ROOT = Path(__file__).resolve().parents[2]
SCREENSHOTS = ROOT / "artifacts" / "screenshots"
ADMIN_EMAIL = "admin@clinic.example"
ADMIN_PASSWORD = "correct horse battery"
SECRET_KEY = "frontend-test-signing-key-long-enough-for-hs256"
CLINIC_ZONE = "Europe/Berlin"
LOOPBACK = {"127.0.0.1", "localhost", "::1", "[::1]"}


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@dataclass
class Server:
    url: str
    process: subprocess.Popen
    log: Path
    viser_port: int

    def api(self) -> httpx.Client:
        """A client signed in as the first admin, for setting things up around the browser."""
        client = httpx.Client(base_url=self.url, timeout=10)
        answer = client.post(
            "/api/auth/token", data={"username": ADMIN_EMAIL, "password": ADMIN_PASSWORD}
        )
        answer.raise_for_status()
        client.headers["Authorization"] = f"Bearer {answer.json()['access_token']}"
        return client


@pytest.fixture(scope="session")
def server(tmp_path_factory) -> Iterator[Server]:
    """`synergyfit serve` as its own process, on a free loopback port, fresh SQLite file."""
    data = tmp_path_factory.mktemp("server")
    port, viser_port = _free_port(), _free_port()
    env = {
        **os.environ,
        "SYNERGYFIT_VISER_PORT": str(viser_port),
        "SYNERGYFIT_DATABASE_URL": f"sqlite:///{data / 'synergyfit.db'}",
        "SYNERGYFIT_DATA_DIR": str(data),
        "SYNERGYFIT_ADMIN_EMAIL": ADMIN_EMAIL,
        "SYNERGYFIT_ADMIN_PASSWORD": ADMIN_PASSWORD,
        "SYNERGYFIT_SECRET_KEY": SECRET_KEY,
        "SYNERGYFIT_CLINIC_TIMEZONE": CLINIC_ZONE,
        "SYNERGYFIT_LOG_LEVEL": "WARNING",
    }
    log = data / "server.log"
    serve = ROOT / ".venv" / "bin" / "synergyfit"
    with log.open("w") as out:
        process = subprocess.Popen(
            [str(serve), "serve", "--host", "127.0.0.1", "--port", str(port)],
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 90  # a hang guard: start-up on a busy shared machine is slow
    while True:
        if process.poll() is not None:
            pytest.fail(f"synergyfit serve exited with {process.returncode}:\n{log.read_text()}")
        try:
            if httpx.get(f"{url}/api/health", timeout=1).status_code == 200:
                break
        except httpx.TransportError:
            pass
        if time.monotonic() > deadline:
            process.kill()
            pytest.fail(f"synergyfit serve did not answer in 90 s:\n{log.read_text()}")
        time.sleep(0.1)
    yield Server(url, process, log, viser_port)
    process.terminate()
    try:
        process.wait(timeout=10)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


@pytest.fixture(scope="session")
def browser() -> Iterator[object]:
    if not CHROMIUM.exists():
        message = f"{CHROMIUM} is missing: run scripts/ensure-chromium.sh"
        if os.environ.get("CI") == "true":
            pytest.fail(message)
        pytest.skip(message)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = launch(playwright)
        yield browser
        browser.close()


@dataclass
class Watch:
    """What a page did that a test must not allow: console errors, uncaught exceptions,
    requests to anywhere but loopback. `allow_http_errors` lists (status, URL regex) of
    failed loads a test provokes on purpose (Chromium logs each as a console error)."""

    console_errors: list[str] = field(default_factory=list)
    outside_requests: list[str] = field(default_factory=list)
    allow_http_errors: list[tuple[int, str]] = field(default_factory=list)
    allow_refused_by_csp: list[str] = field(default_factory=list)
    """URL regexes of loads the page's Content-Security-Policy refuses on purpose."""

    def refused_by_csp(self, url: str) -> bool:
        return any(re.search(pattern, url) for pattern in self.allow_refused_by_csp)

    def allowed(self, text: str, url: str) -> bool:
        status = re.search(r"status of (\d+)", text)
        refused = re.search(r"'(https?://[^']+)'.*Content Security Policy", text)
        return (
            bool(status)
            and any(
                int(status.group(1)) == code and re.search(pattern, url)
                for code, pattern in self.allow_http_errors
            )
        ) or (bool(refused) and self.refused_by_csp(refused.group(1)))


def _outside(url: str) -> bool:
    parts = urlsplit(url)
    if parts.scheme in ("data", "blob", "about", "chrome-error"):
        return False
    return parts.hostname not in LOOPBACK


@pytest.fixture
def watch() -> Watch:
    return Watch()


@pytest.fixture
def context(browser, watch) -> Iterator[object]:
    """A fresh browser profile at 1280×800 whose every request is checked for loopback."""
    context = browser.new_context(viewport={"width": 1280, "height": 800}, accept_downloads=True)

    def guard(route) -> None:
        if _outside(route.request.url):
            watch.outside_requests.append(route.request.url)
            route.abort()
        else:
            route.fallback()

    context.route("**/*", guard)

    def seen(request) -> None:
        # A load the page's policy refuses is reported too, though it never reaches the
        # network; the route above still catches any that would.
        if _outside(request.url) and not watch.refused_by_csp(request.url):
            watch.outside_requests.append(request.url)

    context.on("request", seen)
    yield context
    context.close()


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item, call):
    report = yield
    if report.when == "call":
        item.failed_call = report.failed
    return report


@pytest.fixture
def page(request, context, watch, server) -> Iterator[object]:
    page = context.new_page()
    page.set_default_timeout(10_000)

    def console(message) -> None:
        if message.type == "error":
            url = message.location.get("url", "")
            if not watch.allowed(message.text, url):
                watch.console_errors.append(f"{message.text} ({url})")

    # The 3D view's own page (viser) is replaced by a stand-in in every test but those that
    # ask for `real_3d_view` (tests/frontend/test_view3d.py): in headless Chromium its WebGL
    # runs on SwiftShader, which keeps a core busy for ~10 s per page while it compiles
    # shaders. The other tests check the dashboard around the view, not the view.
    if "real_3d_view" not in request.fixturenames:
        page.route(
            f"http://127.0.0.1:{server.viser_port}/**",
            lambda route: route.fulfill(
                content_type="text/html",
                body="<!doctype html><title>3D view</title><p>3D view</p>",
            ),
        )
    page.on("console", console)
    page.on("pageerror", lambda error: watch.console_errors.append(f"uncaught: {error}"))
    page.on(
        "websocket",
        lambda ws: _outside(ws.url) and watch.outside_requests.append(ws.url),
    )
    yield page
    if getattr(request.node, "failed_call", False):
        screenshot(page, f"failed-{request.node.name}")
    assert watch.outside_requests == [], "requests left loopback"
    assert watch.console_errors == [], "the browser console shows errors"


@pytest.fixture
def real_3d_view() -> None:
    """Ask for it to have the page load viser's real 3D view instead of the stand-in."""


def screenshot(page, name: str, full_page: bool = True) -> Path:
    """Save a screenshot (of the whole page, or of what the window shows) in
    artifacts/screenshots/ (gitignored)."""
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    path = SCREENSHOTS / f"{name}.png"
    page.screenshot(path=str(path), full_page=full_page)
    return path


def element_screenshot(page, locator, name: str) -> Path:
    """Save a screenshot of the part of the page an element covers (a frame, a chart) in
    artifacts/screenshots/; clipped from the page, so a frame that keeps redrawing (the 3D
    view) need not hold still first."""
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    path = SCREENSHOTS / f"{name}.png"
    locator.evaluate("element => element.scrollIntoView({block: 'center'})")
    page.screenshot(path=str(path), clip=locator.bounding_box())
    return path
