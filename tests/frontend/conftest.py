"""Fixtures for the dashboard's browser tests: Debian's Chromium driven by Playwright, and a
page that fails the test on any console error or any request that leaves loopback. The
server is the run's shared `synergyfit serve` (the root conftest's `server`).

Chromium comes from Debian's packages (`scripts/ensure-chromium.sh`, run by `make test`);
Playwright's own browser download does not work here. Without it the tests skip on a
developer's machine and fail under CI=true.
"""

import re
from collections.abc import Iterator
from dataclasses import dataclass, field
from urllib.parse import urlsplit

import pytest

from tests.browser import CHROMIUM, launch, screenshot
from tests.helpers import require

LOOPBACK = {"127.0.0.1", "localhost", "::1", "[::1]"}


@pytest.fixture(scope="module")
def browser() -> Iterator[object]:
    """One Chromium for a test module. Playwright's sync API keeps an event loop running in
    this thread while it is open, so it is closed before the next module, which on the same
    xdist worker may be one that calls `asyncio.run()`."""
    require(str(CHROMIUM), "run scripts/ensure-chromium.sh")
    from playwright.sync_api import expect, sync_playwright

    # an assertion waits as long as an action does: under a loaded CI machine a page's
    # first fetches took over Playwright's 5 s (a patient's session table, 0 rows at 5 s)
    expect.set_options(timeout=10_000)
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
