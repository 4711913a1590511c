"""The live/session page printed: black on white, without the navigation, the
controls or the 3D frame; Chromium's own print rendering, saved as a PDF to look at."""

import time

from playwright.sync_api import expect

from tests.browser import SCREENSHOTS, sign_in


def test_a_finished_session_prints_black_on_white_without_controls(page, server):
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-PRINT"}).json()
    body = {"task": "simulated", "subject": "A", "seed": 5, "speed": 200, "iterations": 30}
    session = api.post(f"/api/patients/{patient['id']}/sessions", json=body).json()
    api.post(f"/api/sessions/{session['id']}/start").raise_for_status()
    while api.get(f"/api/sessions/{session['id']}").json()["state"] == "running":
        time.sleep(0.2)
    sign_in(page, server)
    page.goto(f"{server.url}/#/sessions/{session['id']}")
    expect(page.locator(".state-badge")).to_have_text("Finished")

    page.emulate_media(media="print")
    for hidden in (".topbar", ".controls", "[data-panel='view3d']", ".stream-status"):
        expect(page.locator(hidden).first).to_be_hidden()
    expect(page.locator("figure[data-chart='score']")).to_be_visible()
    for selector in ("h1", ".state-badge", "#result-theta"):
        colour = page.locator(selector).first.evaluate("e => getComputedStyle(e).color")
        assert colour == "rgb(0, 0, 0)", (selector, colour)
    background = page.evaluate("getComputedStyle(document.body).backgroundColor")
    assert background in ("rgb(255, 255, 255)", "rgba(0, 0, 0, 0)"), background
    SCREENSHOTS.mkdir(parents=True, exist_ok=True)
    page.pdf(path=str(SCREENSHOTS / "40-live-printed.pdf"), format="A4", print_background=True)
