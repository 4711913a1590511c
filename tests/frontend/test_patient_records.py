"""Patient records on the dashboard, in Chromium against a real server, at 1280×800 and at 768 px:
archiving and restoring a patient and a session, the running indicator on the patient list,
sessions side by side, and a REST device's presence on the live page."""

import re

import httpx
import pytest
from playwright.sync_api import expect

from tests.browser import points, screenshot, sign_in, wait_for_points
from tests.helpers import poll_until

WIDTHS = [
    pytest.param({"width": 1280, "height": 800}, id="1280"),
    pytest.param({"width": 768, "height": 1024}, id="768"),
]


class RestDevice:
    """A connected session's device over REST, scoring each reach from the θ it is given."""

    def __init__(self, server, session_id: int, token: str) -> None:
        self.http = httpx.Client(
            base_url=f"{server.url}/api/sessions/{session_id}",
            headers={"Authorization": f"Bearer {token}"},
            timeout=10,
        )

    def next(self) -> dict:
        answer = self.http.get("/reaches/next")
        answer.raise_for_status()
        return answer.json()

    def reach(self, best_theta: float = 1.6) -> dict:
        """One reach whose score peaks at `best_theta`."""
        asked = self.next()
        score = 150.0 - 50.0 * (asked["theta"] - best_theta) ** 2
        answer = self.http.post("/reaches", json={"iteration": asked["iteration"], "score": score})
        answer.raise_for_status()
        return answer.json()


def connected_session(server, patient_id: int, iterations: int, start: bool = True):
    api = server.api()
    body = {"task": "connected", "iterations": iterations, "stop_when_confident": False}
    session = api.post(f"/api/patients/{patient_id}/sessions", json=body).json()
    if start:
        api.post(f"/api/sessions/{session['id']}/start").raise_for_status()
    token = api.post(f"/api/sessions/{session['id']}/device-token").json()["token"]
    return session["id"], RestDevice(server, session["id"], token)


def finished_session(server, patient_id: int, iterations: int, best_theta: float) -> int:
    session_id, device = connected_session(server, patient_id, iterations)
    for _ in range(iterations):
        device.reach(best_theta)
    assert device.next()["state"] == "finished"
    return session_id


def new_patient(server, code: str) -> int:
    answer = server.api().post("/api/patients", json={"code": code})
    answer.raise_for_status()
    return answer.json()["id"]


@pytest.mark.parametrize("viewport", WIDTHS)
def test_archive_and_restore_a_session_and_a_patient(page, server, viewport):
    page.set_viewport_size(viewport)
    width = viewport["width"]
    patient = new_patient(server, f"P-ARCHIVE-{width}")
    kept = finished_session(server, patient, 3, 1.4)
    gone = finished_session(server, patient, 3, 1.8)
    sign_in(page, server)
    page.goto(f"{server.url}/#/patients/{patient}")
    rows = page.locator("table.sessions tbody tr")
    expect(rows).to_have_count(2)

    page.get_by_role("button", name=f"Archive session {gone}").click()
    expect(rows).to_have_count(1)
    expect(rows.first).to_have_attribute("data-session", str(kept))
    said = page.get_by_role("status").filter(has_text=f"Session {gone} is archived")
    expect(said).to_be_visible()
    page.get_by_label("Show archived sessions").check()
    expect(rows).to_have_count(2)
    archived_row = page.locator(f"tr[data-session='{gone}']")
    expect(archived_row.locator(".archived-chip")).to_have_text("Archived")
    screenshot(page, f"60-patient-archived-session-shown-{width}")
    api = server.api()
    assert api.get(f"/api/sessions/{gone}").json()["archived_at"] is not None
    archived_row.get_by_role("button", name=f"Restore session {gone}").click()
    expect(archived_row.locator(".archived-chip")).to_have_count(0)
    assert api.get(f"/api/sessions/{gone}").json()["archived_at"] is None

    page.get_by_role("button", name="Archive patient").click()
    notice = page.locator(".archived-notice")
    expect(notice).to_contain_text("not in the patient list, every record kept")
    expect(page.get_by_role("link", name="New session")).to_have_count(0)
    expect(rows).to_have_count(2)  # their sessions stay as they were
    screenshot(page, f"61-patient-archived-{width}")
    page.get_by_role("link", name="Patients", exact=True).first.click()
    listed = page.locator(f"table.patients tr[data-patient='{patient}']")
    expect(page.get_by_role("heading", name="Patients")).to_be_visible()
    expect(listed).to_have_count(0)
    page.get_by_label("Show archived patients").check()
    expect(listed.locator(".archived-chip")).to_have_text("Archived")
    screenshot(page, f"62-patient-list-archived-shown-{width}")
    listed.get_by_role("link", name=f"P-ARCHIVE-{width}").click()
    page.get_by_role("button", name="Restore patient").click()
    expect(notice).to_have_count(0)
    expect(page.get_by_role("link", name="New session")).to_be_visible()

    audit = api.get("/api/audit", params={"patient_id": patient}).json()
    assert [e["action"] for e in audit if e["action"].endswith(("-patient", "-session"))][:4] == [
        "restore-patient",
        "archive-patient",
        "restore-session",
        "archive-session",
    ]


def test_the_patient_list_shows_a_running_session_and_keeps_it_up_to_date(page, server):
    """Its updates are waited for once; the running row is looked at at each width."""
    patient = new_patient(server, "P-RUNNING")
    session_id, device = connected_session(server, patient, 150)
    for _ in range(2):
        device.reach()
    sign_in(page, server)
    row = page.locator(f"table.patients tr[data-patient='{patient}']")
    expect(row.locator("td").first).to_have_text("—")  # no name recorded, as the side says
    live = row.locator("a.live-session")
    expect(live).to_have_text(f"Session {session_id} running, reach 2 of 150")
    expect(live).to_have_attribute("href", f"#/sessions/{session_id}")
    device.reach()  # no reload: the list asks again by itself
    expect(live).to_have_text(f"Session {session_id} running, reach 3 of 150", timeout=10_000)
    for viewport in WIDTHS:
        page.set_viewport_size(viewport.values[0])
        expect(live).to_be_visible()
        expect(live).to_have_text(f"Session {session_id} running, reach 3 of 150")
        screenshot(page, f"63-patient-list-running-{viewport.id}")
    server.api().post(f"/api/sessions/{session_id}/pause").raise_for_status()
    expect(live).to_have_text(f"Session {session_id} paused, reach 3 of 150", timeout=10_000)
    server.api().post(f"/api/sessions/{session_id}/stop").raise_for_status()
    expect(live).to_have_count(0, timeout=10_000)
    expect(row).to_contain_text("—")


@pytest.mark.parametrize("viewport", WIDTHS)
def test_sessions_side_by_side(page, server, watch, viewport):
    page.set_viewport_size(viewport)
    width = viewport["width"]
    patient = new_patient(server, f"P-COMPARE-{width}")
    reaches = {12: 1.3, 20: 1.9, 8: 1.6}
    sessions = {finished_session(server, patient, n, best): n for n, best in reaches.items()}
    first, second, third = sessions
    api = server.api()
    results = {s: api.get(f"/api/sessions/{s}").json()["result"] for s in sessions}

    sign_in(page, server)
    page.goto(f"{server.url}/#/patients/{patient}")
    compare = page.get_by_role("button", name="Compare the chosen sessions")
    expect(compare).to_be_disabled()
    page.get_by_label(f"Compare session {first}").check()
    expect(compare).to_be_disabled()
    page.get_by_label(f"Compare session {second}").check()
    page.get_by_label(f"Compare session {third}").check()
    expect(page.locator("#compare-hint")).to_have_text("3 sessions chosen.")
    screenshot(page, f"64-patient-sessions-chosen-{width}")
    compare.click()

    expect(page.get_by_role("heading", name=f"P-COMPARE-{width}: 3 sessions")).to_be_visible()
    table = page.locator("table.compare-results tbody tr")
    expect(table).to_have_count(3)
    for row, s in zip(table.all(), sessions, strict=True):
        result = results[s]
        expect(row).to_contain_text(f"Session {s}")
        expect(row).to_contain_text(f"{result['theta']:.3f}")
        expect(row).to_contain_text(f"{result['lower']:.3f} to {result['upper']:.3f}")
        expect(row).to_contain_text(f"{sessions[s]} scored")
        expect(row.locator("td.task")).to_have_text("Connected device")  # each session's task
    longest = max(sessions.values())
    for chart in ("compare-theta", "compare-score"):
        assert points(page, chart) == longest
        legend = page.locator(f"figure[data-chart='{chart}'] .u-legend .u-series")
        expect(legend).to_have_count(4)  # the reach, then one line per session
        for s in sessions:
            expect(legend.filter(has_text=f"Session {s} ·")).to_have_count(1)

    # hover values: the legend shows each session's value at the reach under the pointer
    plot = page.locator("figure[data-chart='compare-theta'] .u-over")
    plot.scroll_into_view_if_needed()
    box = plot.bounding_box()
    page.mouse.move(box["x"] + box["width"] * 0.2, box["y"] + box["height"] / 2)
    values = page.locator("figure[data-chart='compare-theta'] .u-legend .u-series .u-value")
    expect(values.nth(1)).to_have_text(re.compile(r"^\d\.\d+"))
    screenshot(page, f"65-compare-{width}")

    page.get_by_text("Reaches, session by session: the numbers as a table").click()
    data = page.locator("details.data table tbody tr")
    expect(data).to_have_count(longest)
    expect(page.locator("details.data table thead")).to_contain_text(f"Session {second}: best θ")
    iterations = api.get(f"/api/sessions/{second}/iterations").json()
    expect(data.nth(longest - 1)).to_contain_text(f"{iterations[-1]['theta_hat']:.3f}")

    # a session of another patient is named, not shown
    other = new_patient(server, f"P-OTHER-{width}")
    stranger = finished_session(server, other, 2, 1.5)
    page.goto(f"{server.url}/#/patients/{patient}/compare/{first},{stranger}")
    expect(page.get_by_role("alert")).to_contain_text(
        f"Session {stranger} is not one of patient P-COMPARE-{width}’s sessions."
    )


def test_a_rest_device_shows_ready_running_and_lost(page, server):
    """Each state is waited for once (lost takes 5 s of silence); the indicator is looked at
    at each width."""
    patient = new_patient(server, "P-REST")
    session_id, device = connected_session(server, patient, 5, start=False)
    sign_in(page, server)
    page.goto(f"{server.url}/#/sessions/{session_id}")
    indicator = page.locator(".device-indicator")

    def at_each_width(text: str, name: str) -> None:
        for viewport in WIDTHS:
            page.set_viewport_size(viewport.values[0])
            expect(indicator).to_be_visible()
            expect(indicator).to_have_text(text)
            screenshot(page, f"{name}-{viewport.id}")

    expect(indicator).to_have_text("Device not connected yet: set it up below")
    assert device.next()["state"] == "created"  # it polls, waiting for Start
    at_each_width("Device ready: press Start", "66-rest-device-ready")
    best = page.locator("dt", has_text="Best θ so far").locator("xpath=following-sibling::dd")
    expect(best).to_have_text("—")  # nothing estimated before a reach
    page.get_by_role("button", name="Start").click()
    expect(page.locator(".state-badge")).to_have_text("Running")
    device.reach()
    device.reach()
    expect(indicator).to_have_text("Device connected: reaches arriving")
    assert wait_for_points(page, "score", 2) == 2
    expect(best).to_have_text(re.compile(r"^\d\.\d{3}$"))
    # silent for 5 s: lost; asking again: back
    expect(indicator).to_have_text("Device lost: waiting for it to reconnect…", timeout=10_000)
    at_each_width("Device lost: waiting for it to reconnect…", "67-rest-device-lost")
    device.next()
    expect(indicator).to_have_text("Device connected: reaches arriving")


def test_practice_sessions_are_kept_out_of_the_patients_results(page, server):
    patient = new_patient(server, "P-PRACTICE")
    real = finished_session(server, patient, 3, 1.4)
    api = server.api()
    body = {"task": "simulated", "iterations": 20, "speed": 1000}
    practice = api.post(f"/api/patients/{patient}/sessions", json=body).json()["id"]
    api.post(f"/api/sessions/{practice}/start").raise_for_status()
    poll_until(
        lambda: api.get(f"/api/sessions/{practice}").json()["result"] is not None,
        what="the practice session's result",
    )
    sign_in(page, server)
    page.goto(f"{server.url}/#/patients/{patient}")
    expect(page.locator("table.sessions tbody tr")).to_have_count(2)  # both listed
    page.get_by_text("Results over sessions: the numbers as a table").click()
    results = page.locator("table.data-table").filter(has_text="Results over sessions")
    expect(results.locator("tbody tr")).to_have_count(1)
    expect(results.locator("tbody tr")).to_contain_text(str(real))
    expect(page.get_by_text("1 practice (simulated) session is not plotted")).to_be_visible()
