"""The live page's progress line once a reach has failed: the scored reaches against the
planned ones, and how many were repeated, in one short line (the note under it says why)."""

from playwright.sync_api import expect

from tests.browser import sign_in


def test_the_progress_line_counts_scored_reaches_and_repeats(page, server, watch):
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-PROGRESS"}).json()
    body = {"task": "connected", "iterations": 4}
    session = api.post(f"/api/patients/{patient['id']}/sessions", json=body).json()
    api.post(f"/api/sessions/{session['id']}/start").raise_for_status()
    token = api.post(f"/api/sessions/{session['id']}/device-token").json()["token"]
    device = {"Authorization": f"Bearer {token}"}
    for index, seconds in enumerate((1.0, 3.5, 1.0), start=1):  # the second took too long
        reach = {"iteration": index, "end_error_cm": 0.6, "reach_time_s": seconds}
        answer = api.post(f"/api/sessions/{session['id']}/reaches", json=reach, headers=device)
        answer.raise_for_status()
    sign_in(page, server)
    expect(page.get_by_role("heading", name="Patients")).to_be_visible()
    page.goto(f"{server.url}/#/sessions/{session['id']}")
    expect(page.locator(".progress-text")).to_have_text("Reach 2 of 4 · 1 repeated")
    expect(page.locator(".progress-note")).to_contain_text("2 scored, 1 repeated")
