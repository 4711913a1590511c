"""The dashboard printed: black on white, without the navigation, the controls or the 3D
frame; Chromium's own print rendering saved as A4 PDFs (the live/session page, the patient
page, sessions side by side) and rasterised by poppler's pdftoppm to look at."""

import subprocess
import time

import pytest
from playwright.sync_api import expect

from tests.browser import SCREENSHOTS, sign_in
from tests.helpers import ADMIN_PASSWORD, require

POPPLER = "run scripts/ensure-poppler.sh"
A4_CSS_PX = 794
"""An A4 page's width in CSS pixels (210 mm at 96 px an inch): what print lays out to."""


def finished_simulated(api, patient: dict, seed: int) -> dict:
    body = {"task": "simulated", "subject": "A", "seed": seed, "speed": 200, "iterations": 30}
    session = api.post(f"/api/patients/{patient['id']}/sessions", json=body).json()
    api.post(f"/api/sessions/{session['id']}/start").raise_for_status()
    while (answer := api.get(f"/api/sessions/{session['id']}").json())["state"] == "running":
        time.sleep(0.2)
    return answer


def finished_connected(api, patient: dict, reaches: int, best: float) -> dict:
    """A real patient's session over REST whose score peaks at θ = `best`."""
    body = {"task": "connected", "iterations": reaches, "stop_when_confident": False}
    session = api.post(f"/api/patients/{patient['id']}/sessions", json=body).json()
    api.post(f"/api/sessions/{session['id']}/start").raise_for_status()
    token = api.post(f"/api/sessions/{session['id']}/device-token").json()["token"]
    device = {"Authorization": f"Bearer {token}"}
    url = f"/api/sessions/{session['id']}/reaches"
    for _ in range(reaches):
        asked = api.get(f"{url}/next", headers=device).json()
        score = 150.0 - 60.0 * (asked["theta"] - best) ** 2
        api.post(
            url, json={"iteration": asked["iteration"], "score": score}, headers=device
        ).raise_for_status()
    return api.get(f"/api/sessions/{session['id']}").json()


def printed(page, name: str) -> list:
    """The page printed to an A4 PDF in artifacts/screenshots/, and each of its pages as a
    PNG beside it (pdftoppm, 70 dpi); the PNGs."""
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    pdf = SCREENSHOTS / f"{name}.pdf"
    page.pdf(path=str(pdf), format="A4", print_background=True)
    for old in SCREENSHOTS.glob(f"{name}-page-*.png"):
        old.unlink()
    subprocess.run(
        [require("pdftoppm", POPPLER), "-png", "-r", "70", str(pdf), str(SCREENSHOTS / name)],
        check=True,
    )
    return sorted(SCREENSHOTS.glob(f"{name}-*.png"))


def columns_line_up(page) -> None:
    """In every visible table, each row has as many visible cells as the header."""
    counts = page.evaluate(
        """() => [...document.querySelectorAll('table')]
            .filter((t) => t.offsetParent !== null)
            .map((t) => [...t.rows].map((r) =>
                [...r.cells].filter((c) => getComputedStyle(c).display !== 'none').length))"""
    )
    for table in counts:
        assert len(set(table)) <= 1, table


def fits_the_paper(page) -> None:
    """Printed at A4's width, nothing runs past the page's edge."""
    wide = page.evaluate(
        """(width) => [...document.querySelectorAll('main *')]
            .filter((e) => e.getBoundingClientRect().right > width + 1
                && e.offsetParent !== null)
            .map((e) => e.tagName + '.' + e.className)""",
        A4_CSS_PX,
    )
    assert wide == [], wide


def prints_clean(page) -> None:
    page.emulate_media(media="print")
    page.set_viewport_size({"width": A4_CSS_PX, "height": 1123})
    for hidden in (".topbar", ".controls", "[data-panel='view3d']", ".stream-status"):
        if page.locator(hidden).count():
            expect(page.locator(hidden).first).to_be_hidden()
    for selector in ("h1", ".state-badge", "#result-theta"):
        if page.locator(selector).count():
            colour = page.locator(selector).first.evaluate("e => getComputedStyle(e).color")
            assert colour == "rgb(0, 0, 0)", (selector, colour)
    background = page.evaluate("getComputedStyle(document.body).backgroundColor")
    assert background in ("rgb(255, 255, 255)", "rgba(0, 0, 0, 0)"), background
    assert "--" not in page.locator("main").inner_text()  # no empty chart legend printed
    columns_line_up(page)
    fits_the_paper(page)


@pytest.fixture
def record(server):
    """A real patient with two connected sessions (the first accepted, by override) and a
    simulated practice session."""
    api = server.api()
    patient = api.post(
        "/api/patients",
        json={"code": "P-PRINT", "side": "right", "prosthesis_serial": "SE-PRINT-1"},
    ).json()
    first = finished_connected(api, patient, 14, 1.5)
    second = finished_connected(api, patient, 14, 1.7)
    signed = {"password": ADMIN_PASSWORD, "override_reason": "a short session, seen by hand"}
    api.post(f"/api/sessions/{first['id']}/accept", json=signed).raise_for_status()
    practice = finished_simulated(api, patient, 5)
    return patient, first, second, practice


def test_the_session_the_patient_and_the_comparison_print_on_a4(page, server, record):
    patient, first, second, practice = record
    sign_in(page, server)
    pages = {}
    page.goto(f"{server.url}/#/sessions/{practice['id']}")
    expect(page.locator(".state-badge")).to_have_text("Finished")
    expect(page.locator("figure[data-chart='score']")).to_be_visible()
    prints_clean(page)
    expect(page.locator("figure[data-chart='score']")).to_be_visible()
    pages["session"] = printed(page, "40-session-printed")

    page.emulate_media(media="screen")
    page.set_viewport_size({"width": 1280, "height": 800})
    page.goto(f"{server.url}/#/patients/{patient['id']}")
    expect(page.get_by_role("heading", name="Patient P-PRINT")).to_be_visible()
    expect(page.locator(".prosthesis-history")).to_be_visible()
    prints_clean(page)
    pages["patient"] = printed(page, "41-patient-printed")

    page.emulate_media(media="screen")
    page.set_viewport_size({"width": 1280, "height": 800})
    page.goto(f"{server.url}/#/patients/{patient['id']}/compare/{first['id']},{second['id']}")
    expect(page.locator("figure[data-chart]").first).to_be_visible()
    prints_clean(page)
    pages["compare"] = printed(page, "42-compare-printed")
    assert all(pages.values()), pages
