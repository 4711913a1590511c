"""Every page of the dashboard on a phone (390 px) and a tablet (768 px): nothing wider than
the window (no sideways scrolling; a wide table scrolls inside its own frame), screenshots
of each to look at."""

import time

import pytest
from playwright.sync_api import expect

from tests.browser import screenshot, sign_in
from tests.helpers import ADMIN_PASSWORD, finished_connected, poll_until

WIDTHS = [
    pytest.param({"width": 390, "height": 844}, id="390"),
    pytest.param({"width": 768, "height": 1024}, id="768"),
]


@pytest.fixture(scope="module")
def record(server) -> tuple[dict, dict, dict]:
    """A patient with a connected session (accepted, by override) and a simulated one."""
    api = server.api()
    patient = api.post(
        "/api/patients",
        json={
            "code": "P-WIDTHS-0123456789",
            "display_name": "A patient with a rather long display name",
            "side": "left",
            "prosthesis_model": "Elbow E2",
            "prosthesis_serial": "SE-2231-0457",
        },
    ).json()
    connected = finished_connected(api, {}, patient, reaches=8)
    signed = {"password": ADMIN_PASSWORD, "override_reason": "a short session"}
    api.post(f"/api/sessions/{connected['id']}/accept", json=signed).raise_for_status()
    api.post(
        f"/api/sessions/{connected['id']}/notes",
        json={"text": "A note long enough to wrap over several lines on a phone's screen."},
    ).raise_for_status()
    body = {"task": "simulated", "subject": "A", "seed": 3, "speed": 200, "iterations": 20}
    simulated = api.post(f"/api/patients/{patient['id']}/sessions", json=body).json()
    api.post(f"/api/sessions/{simulated['id']}/start").raise_for_status()
    while api.get(f"/api/sessions/{simulated['id']}").json()["state"] == "running":
        time.sleep(0.2)
    return patient, connected, simulated


def overflow(page) -> dict:
    return page.evaluate(
        """() => ({
            scrollWidth: document.documentElement.scrollWidth,
            innerWidth: window.innerWidth,
            wide: [...document.querySelectorAll('body *')]
                .filter((e) => e.getBoundingClientRect().right > window.innerWidth + 1
                    && !e.closest('.table-wrap'))
                .slice(0, 5)
                .map((e) => e.tagName + '.' + e.className),
        })"""
    )


@pytest.mark.parametrize("viewport", WIDTHS)
def test_no_page_is_wider_than_a_phone_or_a_tablet(page, server, record, viewport):
    patient, connected, simulated = record
    page.set_viewport_size(viewport)
    width = viewport["width"]
    page.goto(f"{server.url}/#/signin")
    expect(page.get_by_role("button", name="Sign in")).to_be_visible()
    pages = {"signin": None}
    sign_in(page, server)
    expect(page.get_by_role("heading", name="Patients")).to_be_visible()
    pages |= {
        "patients": None,
        "patient-new": "#/patients/new",
        "patient": f"#/patients/{patient['id']}",
        "patient-edit": f"#/patients/{patient['id']}/edit",
        "session-new": f"#/patients/{patient['id']}/sessions/new",
        "session-connected": f"#/sessions/{connected['id']}",
        "session-simulated": f"#/sessions/{simulated['id']}",
        "compare": f"#/patients/{patient['id']}/compare/{connected['id']},{simulated['id']}",
        "clinicians": "#/clinicians",
        "audit": "#/audit",
    }
    seen = {}
    for name, route in pages.items():
        if route is not None:
            page.goto(f"{server.url}/{route}")
        expect(page.locator("main h1").first).to_be_visible()
        # the page's own data and fonts, not "networkidle": a session's page keeps its 3D
        # view's frame loading and its sockets open, and never went idle within 30 s once
        page.wait_for_load_state("load")
        expect(page.get_by_text("Loading…")).to_have_count(0)
        page.evaluate("document.fonts.ready.then(() => true)")
        screenshot(page, f"90-width-{width}-{name}")
        seen[name] = overflow(page)
    too_wide = {n: m for n, m in seen.items() if m["scrollWidth"] > m["innerWidth"]}
    assert too_wide == {}, too_wide


def test_the_method_card_holds_each_of_its_words_on_a_phone(page, server, record):
    """The live page's "The method is" card at 390 px: the longest word it shows fits its
    card (each word a mode of the method, as the live page writes it there)."""
    _, _, simulated = record
    page.set_viewport_size({"width": 390, "height": 844})
    sign_in(page, server)
    expect(page.get_by_role("heading", name="Patients")).to_be_visible()
    page.goto(f"{server.url}/#/sessions/{simulated['id']}")
    mode = page.locator(".big-number.mode")
    expect(mode).not_to_have_text("—")
    words = page.evaluate("async () => Object.values((await import('/format.js')).MODE_WORDS)")
    assert "Exploring" in words
    for word in words:
        mode.evaluate("(element, word) => { element.textContent = word; }", word)
        wide = mode.evaluate("element => element.scrollWidth - element.clientWidth")
        assert wide <= 0, f"{word!r} is {wide} px wider than its card"


def test_a_long_legend_entry_wraps_as_one_text_on_a_phone(page, server, record):
    """The comparison's legend at 390 px: a session's long name wraps as text, its marker
    before its first word and its value after its last, not each on a line of its own."""
    patient, connected, simulated = record
    page.set_viewport_size({"width": 390, "height": 844})
    sign_in(page, server)
    expect(page.get_by_role("heading", name="Patients")).to_be_visible()
    page.goto(
        f"{server.url}/#/patients/{patient['id']}/compare/{connected['id']},{simulated['id']}"
    )
    entries = page.locator(".u-legend tr.u-series", has_text="Session")
    expect(entries.first).to_be_visible()
    page.wait_for_load_state("networkidle", timeout=30_000)

    def laid_out() -> list[dict]:
        return entries.evaluate_all(
            """rows => rows.map((row) => {
                const box = (selector) => row.querySelector(selector).getBoundingClientRect();
                const lines = row.querySelector(".u-label").getClientRects();
                return {marker: box(".u-marker").top, first: lines[0].top,
                        last: lines[lines.length - 1].top, value: box(".u-value").top,
                        lines: lines.length};
            })"""
        )

    def as_text(boxes: list[dict]) -> bool:  # the marker on the name's first line, the value
        return all(  # on its last
            abs(b["marker"] - b["first"]) < 12 and abs(b["value"] - b["last"]) < 12 for b in boxes
        )

    boxes = poll_until(lambda: as_text(seen := laid_out()) and seen, 10, "the legend as text")
    assert any(b["lines"] > 1 for b in boxes), boxes  # a name long enough to wrap
