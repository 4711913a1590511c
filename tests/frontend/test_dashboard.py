"""The clinician dashboard in real Chromium against a real server.

Each test signs in through the page, as a clinician would; set-up the test does not look at
(an extra patient, a device) goes through the API. The `page` fixture fails any test whose
page logs a console error or sends a request off loopback.
"""

import json
import re
import threading
import time
from datetime import UTC, datetime, timedelta
from pathlib import Path
from urllib.parse import parse_qs, urlsplit

import jwt
import pytest
from playwright.sync_api import expect
from websockets.sync.client import connect

from tests.browser import points, screenshot, sign_in, wait_for_points
from tests.helpers import ADMIN_EMAIL, ADMIN_PASSWORD, SECRET_KEY

EVENTS = re.compile(r"/api/sessions/\d+/events")


def test_sign_in_wrong_password_expired_token_and_sign_out(page, server, watch):
    watch.allow_http_errors.append((401, r"/api/(auth/token|auth/me)"))
    page.goto(f"{server.url}/")
    expect(page.get_by_role("heading", name="Sign in to SynergyFit")).to_be_visible()
    screenshot(page, "01-sign-in")

    # keyboard only: the email field has focus, Tab moves on, Enter submits
    expect(page.get_by_label("Email")).to_be_focused()
    page.keyboard.type(ADMIN_EMAIL)
    page.keyboard.press("Tab")
    page.keyboard.type("not the password")
    page.keyboard.press("Enter")
    expect(page.get_by_role("alert")).to_have_text(
        "The email or password is not right. Check them and try again."
    )
    screenshot(page, "02-sign-in-wrong-password")

    # too many failures for one email: the limiter's 429, in words (another email than the
    # admin's, whose sign-ins the other tests need)
    watch.allow_http_errors.append((429, r"/api/auth/token$"))
    page.get_by_label("Email").fill("nobody@clinic.example")
    for _ in range(5):
        page.get_by_label("Password").fill("guess")
        page.get_by_role("button", name="Sign in").click()
        expect(page.get_by_role("button", name="Sign in")).to_be_enabled()
    page.get_by_label("Password").fill("guess")
    page.get_by_role("button", name="Sign in").click()
    expect(page.get_by_role("alert")).to_have_text(
        re.compile(
            r"^Too many failed sign-ins\. Wait (about \d+ minutes|\d+ seconds), then try again\.$"
        )
    )

    page.get_by_label("Email").fill(ADMIN_EMAIL)
    page.get_by_label("Password").fill(ADMIN_PASSWORD)
    page.keyboard.press("Enter")
    expect(page.get_by_role("heading", name="Patients")).to_be_visible()
    expect(page.locator("#who-name")).to_contain_text(ADMIN_EMAIL)

    # an expired sign-in: the server refuses the token and the page says why
    expired = jwt.encode(
        {
            "sub": "1",
            "iat": datetime.now(UTC) - timedelta(hours=9),
            "exp": datetime.now(UTC) - timedelta(hours=1),
        },
        SECRET_KEY,
        algorithm="HS256",
    )
    page.evaluate("t => sessionStorage.setItem('synergyfit.token', t)", expired)
    page.goto(f"{server.url}/#/patients/new")
    page.reload()
    expect(page.get_by_text("Your sign-in has expired. Please sign in again.")).to_be_visible()
    screenshot(page, "03-sign-in-expired")
    page.get_by_label("Email").fill(ADMIN_EMAIL)
    page.get_by_label("Password").fill(ADMIN_PASSWORD)
    page.get_by_role("button", name="Sign in").click()
    expect(page.get_by_role("heading", name="New patient")).to_be_visible()  # back where it was

    # an address that is no longer there: said in words, with a way back
    watch.allow_http_errors.append((404, r"/api/sessions/9999$"))
    page.goto(f"{server.url}/#/sessions/9999")
    expect(page.get_by_role("alert")).to_contain_text(
        "This session was not found. It may have been removed, or the link is out of date."
    )
    page.get_by_role("link", name="Go to the patient list").click()
    expect(page.get_by_role("heading", name="Patients")).to_be_visible()

    page.get_by_role("button", name="Sign out").click()
    expect(page.get_by_text("You have signed out.")).to_be_visible()
    assert page.evaluate("sessionStorage.getItem('synergyfit.token')") is None


def test_patient_form_shows_each_problem_next_to_its_field(page, server, watch):
    watch.allow_http_errors.append((409, r"/api/patients$"))  # the taken code, on purpose
    server.api().post("/api/patients", json={"code": "TAKEN-1"}).raise_for_status()
    sign_in(page, server)
    page.get_by_role("link", name="New patient").click()
    page.get_by_label("Code").fill("no spaces allowed")
    page.get_by_label("Forearm, cm").fill("5")
    page.get_by_role("button", name="Create patient").click()
    code_error = page.locator("[data-field='code'] .field-error")
    forearm_error = page.locator("[data-field='forearm_cm'] .field-error")
    expect(code_error).to_contain_text("Not a valid code")
    expect(forearm_error).to_have_text("Must be 29 to 38 cm.")  # the server's own limits
    expect(page.get_by_label("Code")).to_have_attribute("aria-invalid", "true")
    expect(page.get_by_label("Code")).to_be_focused()
    screenshot(page, "04-patient-form-errors")

    # the server's refusal of a taken code lands next to the code too
    page.get_by_label("Code").fill("TAKEN-1")
    page.get_by_label("Forearm, cm").fill("36")
    page.get_by_role("button", name="Create patient").click()
    expect(code_error).to_have_text(
        "A patient with code TAKEN-1 already exists. Choose another code."
    )
    expect(forearm_error).to_be_hidden()

    page.get_by_label("Code").fill("P-FORM")
    page.get_by_label("Upper arm, cm").fill("29.5")
    page.get_by_label("Side", exact=True).select_option("left")  # the amputated side
    page.get_by_role("button", name="Create patient").click()
    expect(page.get_by_role("heading", name="Patient P-FORM")).to_be_visible()

    page.get_by_role("link", name="Edit patient").click()
    page.get_by_label("Forearm, cm").fill("80")
    page.get_by_role("button", name="Save changes").click()
    expect(forearm_error).to_be_visible()
    page.get_by_label("Forearm, cm").fill("35")
    page.get_by_label("Notes").fill("Prefers a slower elbow.")
    page.get_by_role("button", name="Save changes").click()
    expect(page.get_by_role("heading", name="Patient P-FORM")).to_be_visible()
    expect(page.locator(".record")).to_contain_text("35.0 cm")
    expect(page.locator(".record")).to_contain_text("Prefers a slower elbow.")


def test_a_simulated_session_end_to_end(page, server, watch):
    # The event stream goes through a proxy the test can cut, as a network drop would.
    sockets, cut = [], threading.Event()

    def proxy(ws) -> None:
        if cut.is_set():
            sockets.append((ws, None))  # accepted, silent: the page is still reconnecting
        else:
            sockets.append((ws, ws.connect_to_server()))

    page.route_web_socket(EVENTS, proxy)

    sign_in(page, server)
    page.get_by_role("link", name="New patient").click()
    page.get_by_label("Code").fill("P-LIVE")
    page.get_by_label("Upper arm, cm").fill("30")
    page.get_by_label("Forearm, cm").fill("36")
    page.get_by_role("button", name="Create patient").click()
    expect(page.get_by_role("heading", name="Patient P-LIVE")).to_be_visible()
    page.get_by_role("link", name="New session").click()

    expect(page.get_by_role("heading", name="New session for P-LIVE")).to_be_visible()
    expect(page.get_by_label("A simulated person")).to_be_checked()
    tunings = {t["name"]: t for t in server.api().get("/api/personalizers").json()}
    chooser = page.get_by_label("Method", exact=True)
    expect(chooser).to_be_hidden()  # the method is detail: under "Advanced"
    page.get_by_text("Advanced: the method and its settings").click()
    default = next(t for t in tunings.values() if t["default"])
    expect(chooser).to_have_value(default["name"])
    expect(chooser.locator("option:checked")).to_have_text(f"{default['label']} (recommended)")
    expect(page.locator(".method-description")).to_have_text(default["description"])
    for name in ("paper", "grey-box"):  # each tuning's own defaults are filled in
        chooser.select_option(name)
        expect(page.locator(".method-description")).to_have_text(tunings[name]["description"])
        gain = next(s for s in tunings[name]["settings"] if s["name"] == "optimizer_gain")
        expect(page.get_by_label("optimizer gain")).to_have_value(str(gain["default"]))
    page.get_by_role("radio", name=re.compile("^Study participant A")).check()
    page.get_by_label("Number of reaches").fill("60")
    page.get_by_label("Seed").fill("4")
    page.get_by_label("Speed, reaches per second").fill("10")
    page.get_by_label(re.compile("^Stop when confident")).uncheck()
    screenshot(page, "05-new-session")
    page.get_by_role("button", name="Create session").click()

    state = page.locator(".state-badge")
    expect(state).to_have_text("Ready to start")
    expect(page.locator(".stream-status")).to_have_text("Live data")
    view3d = page.locator("[data-panel='view3d']")
    expect(view3d.locator("iframe")).to_have_attribute(  # the scene's socket, URL-encoded
        "src", re.compile(rf"^http://127\.0\.0\.1:{server.viser_port}/\?websocket=ws%3A%2F%2F")
    )
    socket = parse_qs(urlsplit(view3d.locator("iframe").get_attribute("src")).query)["websocket"]
    assert socket[0].startswith(f"ws://127.0.0.1:{server.viser_port}/session/")
    assert points(page, "score") == 0
    screenshot(page, "06-live-created")

    page.get_by_role("button", name="Start").click()
    expect(state).to_have_text("Running")
    first = wait_for_points(page, "score", 3)
    assert wait_for_points(page, "theta", first + 2) > first  # the charts gain points

    # the stream drops: the page says so, reconnects by itself and catches up, no gap
    cut.set()
    dropped, upstream = sockets[-1]
    dropped.close(code=4000, reason="test: network drop")
    upstream.close()
    expect(page.locator(".stream-status")).to_contain_text("reconnecting")
    screenshot(page, "07-live-reconnecting")
    time.sleep(0.6)  # the session goes on meanwhile
    cut.clear()
    sockets[-1][0].close(code=4000, reason="test: network back")
    expect(page.locator(".stream-status")).to_have_text("Live data")

    wait_for_points(page, "score", 15)
    page.get_by_role("button", name="Pause").click()
    expect(state).to_have_text("Paused")
    time.sleep(0.3)
    held = points(page, "score")
    time.sleep(1.5)
    assert points(page, "score") == held, "points arrived while paused"
    expect(page.locator(".progress-text")).to_have_text(f"Reach {held} of 60")
    screenshot(page, "08-live-paused")

    page.get_by_role("button", name="Resume").click()
    expect(state).to_have_text("Running")
    expect(state).to_have_text("Finished", timeout=20_000)
    result = page.locator("#result-theta")
    expect(result).to_have_text(re.compile(r"^θ = \d\.\d{3}$"))
    expect(page.locator(".verdict")).to_have_text(re.compile("Converged|Not converged|Not found"))
    # grey-box (the tuning chosen above) reports no uncertainty, and the panel says so
    expect(page.locator(".interval")).to_have_text(
        "No interval: this personalizer reports no uncertainty."
    )
    expect(page.locator(".progress-text")).to_have_text("Reach 60 of 60")

    session_id = int(re.search(r"#/sessions/(\d+)", page.url).group(1))
    api = server.api()
    rows = api.get(f"/api/sessions/{session_id}/iterations").json()
    assert [r["index"] for r in rows] == list(range(1, len(rows) + 1))
    for chart in ("score", "theta", "estimates", "mode"):
        assert points(page, chart) == len(rows), f"{chart}: a gap or a repeat after reconnecting"
    finished = api.get(f"/api/sessions/{session_id}").json()
    assert result.text_content() == f"θ = {finished['result']['theta']:.3f}"
    assert finished["personalized_theta"] is None  # nothing is the patient's until accepted
    screenshot(page, "09-live-finished")
    page.get_by_role("button", name=f"Accept θ = {finished['result']['theta']:.3f}…").click()
    dialog = page.locator("dialog.sign")
    if finished["result"]["verdict"] != "converged":  # this seed's verdict: an override
        dialog.get_by_label("Why accept it anyway").fill("Good enough for today.")
    dialog.get_by_label("Your password, to sign").fill(ADMIN_PASSWORD)
    dialog.get_by_role("button", name=re.compile("^(Override and accept|Accept) θ")).click()
    expect(page.locator(".decision.accepted")).to_contain_text("is the patient’s")
    finished = api.get(f"/api/sessions/{session_id}").json()
    assert finished["accepted"] is True
    assert finished["personalized_theta"] == finished["result"]["theta"]
    screenshot(page, "09b-live-accepted")

    page.get_by_role("link", name="Back to the patient").click()
    expect(page.get_by_role("heading", name="Patient P-LIVE")).to_be_visible()
    row = page.locator(f"tr[data-session='{session_id}']")
    expect(row).to_contain_text("Finished")
    expect(row).to_contain_text(f"{finished['personalized_theta']:.3f}")
    expect(row).to_contain_text("60 scored")
    expect(row).to_contain_text("accepted")
    expect(page.locator(".current-theta .personalized")).to_have_text(
        f"{finished['personalized_theta']:.3f}"
    )
    # a simulated session is practice: counted beside the patient's results, not plotted
    expect(page.get_by_text("1 practice (simulated) session is not plotted")).to_be_visible()
    expect(page.locator(".current-theta")).to_contain_text(f"Accepted from session {session_id}")
    screenshot(page, "10-patient-page")

    pdf = row.get_by_role("button", name=f"Session {session_id} report (PDF)")
    with page.expect_download(timeout=60_000) as download:  # plots take a while on a busy CI
        pdf.click()
    assert download.value.suggested_filename.endswith(f"session-{session_id}.pdf")
    assert Path(download.value.path()).read_bytes()[:5] == b"%PDF-"

    page.get_by_role("link", name="Patients", exact=True).first.click()
    page.get_by_label("Search patients").fill("live")
    patients = page.locator("table.patients tbody tr")
    expect(patients).to_have_count(1)
    expect(patients.first).to_contain_text("P-LIVE")
    expect(patients.first).to_contain_text(f"{finished['personalized_theta']:.3f}")
    screenshot(page, "11-patient-list")


@pytest.mark.parametrize("viewport", [{"width": 820, "height": 1180}])
def test_a_connected_session_at_tablet_width(page, server, watch, viewport):
    page.set_viewport_size(viewport)
    patient = server.api().post("/api/patients", json={"code": "P-VR"}).json()
    sign_in(page, server)
    page.goto(f"{server.url}/#/patients/{patient['id']}/sessions/new")
    page.get_by_label("The patient, on a connected device").check()
    page.get_by_text("Advanced: the method and its settings").click()
    page.get_by_label("Method", exact=True).select_option("grey-box")
    expect(page.get_by_label("Seed")).to_be_hidden()
    page.get_by_label("Number of reaches").fill("3")
    page.get_by_role("button", name="Create session").click()

    expect(page.locator(".state-badge")).to_have_text("Ready to start")
    device = page.locator(".device-indicator")
    expect(device).to_have_text("Device not connected yet: set it up below")
    token = page.get_by_label("Device token").input_value()
    url = page.get_by_label("The device connects to (WebSocket)").input_value()
    assert url.startswith("ws://127.0.0.1:") and url.endswith("/task") and token not in url
    screenshot(page, "12-connected-tablet")

    bearer = {"Authorization": f"Bearer {token}"}
    with connect(url, additional_headers=bearer) as vr:  # before Start: the page says what to do
        assert json.loads(vr.recv())["iteration"] == 1
        expect(device).to_have_text("Device ready: press Start")
        page.get_by_role("button", name="Start").click()
        expect(page.locator(".state-badge")).to_have_text("Running")
        expect(device).to_have_text("Device connected: reaches arriving")
        for i in (1, 2):
            vr.send(json.dumps({"iteration": i, "end_error_cm": 1.5, "reach_time_s": 1.1}))
            assert json.loads(vr.recv())["iteration"] == i + 1
    expect(device).to_have_text("Device lost: waiting for it to reconnect…")
    screenshot(page, "12b-connected-device-lost-tablet")
    with connect(url, additional_headers=bearer) as vr:  # back, at the reach it was expected
        assert json.loads(vr.recv())["iteration"] == 3
        expect(device).to_have_text("Device connected: reaches arriving")
        vr.send(json.dumps({"iteration": 3, "end_error_cm": 1.5, "reach_time_s": 1.1}))
        assert json.loads(vr.recv())["iteration"] == 4
        expect(page.locator(".state-badge")).to_have_text("Finished")
    assert points(page, "score") == 3
    screenshot(page, "13-connected-finished-tablet")

    page.reload()  # the token was shown once: not again
    expect(page.locator(".state-badge")).to_have_text("Finished")
    expect(page.get_by_label("Device token")).to_have_count(0)


def test_custom_subject_problems_are_shown_next_to_the_parameters(page, server, watch):
    watch.allow_http_errors.append((422, r"/api/patients/\d+/sessions$"))  # on purpose
    patient = server.api().post("/api/patients", json={"code": "P-CUSTOM"}).json()
    sign_in(page, server)
    page.goto(f"{server.url}/#/patients/{patient['id']}/sessions/new")
    page.get_by_label("Your own model").check()
    page.get_by_text("Advanced: the method and its settings").click()
    page.get_by_label("Method", exact=True).select_option("grey-box")
    lam = page.get_by_label("λ: the preference map")
    expect(lam).to_have_value("-158.15 529.18 -293.34")  # starts from subject A

    lam.fill("-158.15 529.18")  # the browser finds this one
    page.get_by_role("button", name="Create session").click()
    expect(page.locator("[data-field='subject.lam'] .field-error")).to_have_text("Enter 3 numbers.")

    lam.fill("158.15 529.18 -293.34")  # the server finds this one: the map must be concave
    page.get_by_role("button", name="Create session").click()
    expect(page.locator("[data-field='subject.lam'] .field-error")).to_have_text(
        "λ0 must be < 0: the preference map is concave."
    )
    expect(lam).to_be_focused()
    screenshot(page, "14-custom-subject-error")

    lam.fill("-120 400 -200")
    page.get_by_role("button", name="Create session").click()
    expect(page.locator(".state-badge")).to_have_text("Ready to start")
    sessions = server.api().get(f"/api/patients/{patient['id']}/sessions").json()
    assert sessions[-1]["subject"]["lam"] == [-120, 400, -200]

    # stopping asks first; Escape or "Keep going" changes nothing
    stop = page.get_by_role("button", name="Stop…")
    stop.click()
    dialog = page.get_by_role("dialog", name="Stop this session?")
    expect(dialog).to_be_visible()
    expect(dialog.get_by_role("button", name="Keep going")).to_be_focused()
    screenshot(page, "15-stop-confirmation")
    page.keyboard.press("Escape")
    expect(dialog).to_be_hidden()
    expect(page.locator(".state-badge")).to_have_text("Ready to start")
    stop.click()
    dialog.get_by_role("button", name="Stop the session").click()
    expect(page.locator(".state-badge")).to_have_text("Stopped")
    expect(page.locator(".result")).to_contain_text("its result cannot be accepted")


def test_hold_release_notes_and_reject_on_the_live_page(page, server, watch):
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-HOLD"}).json()
    body = {"task": "simulated", "subject": "B", "seed": 3, "speed": 8, "iterations": 40}
    session = api.post(f"/api/patients/{patient['id']}/sessions", json=body).json()
    sign_in(page, server)
    page.goto(f"{server.url}/#/sessions/{session['id']}")
    page.get_by_role("button", name="Start").click()
    wait_for_points(page, "score", 3)

    page.get_by_label("or at (0.8 to 2.4)").fill("1.6")
    page.get_by_role("button", name="Hold there").click()
    expect(page.locator("#held-status")).to_have_text(re.compile(r"^θ held at 1\.600"))
    assert api.get(f"/api/sessions/{session['id']}").json()["held_theta"] == 1.6
    page.get_by_label("Add a note").fill("Held θ while the socket was adjusted.")
    page.get_by_role("button", name="Add note").click()
    notes = page.locator("ol.notes li")
    expect(notes).to_have_count(1)
    expect(notes.first).to_contain_text("Held θ while the socket was adjusted.")
    expect(notes.first).to_contain_text("Administrator")
    expect(notes.first).to_contain_text(re.compile(r"at reach \d+"))  # the reach it was written at
    screenshot(page, "16-live-held-with-note")
    wait_for_points(page, "score", points(page, "score") + 4)
    page.get_by_role("button", name="Release θ").click()
    expect(page.get_by_role("button", name=re.compile(r"^Hold θ at "))).to_be_visible()

    expect(page.locator(".state-badge")).to_have_text("Finished", timeout=30_000)
    rows = api.get(f"/api/sessions/{session['id']}/iterations").json()
    held = [r["theta"] for r in rows if r["held"]]
    assert held and held[-1] == 1.6
    page.get_by_role("button", name="Reject…").click()
    dialog = page.get_by_role("dialog", name="Reject this result?")
    dialog.get_by_label("Why reject it").fill("θ was held for most of it.")
    dialog.get_by_label("Your password, to sign").fill(ADMIN_PASSWORD)
    dialog.get_by_role("button", name="Reject the result").click()
    expect(page.locator(".decision.rejected")).to_contain_text("the patient’s θ is unchanged")
    screenshot(page, "17-live-rejected")
    assert api.get(f"/api/sessions/{session['id']}").json()["accepted"] is False
    assert api.get(f"/api/patients/{patient['id']}").json()["personalized_theta"] is None
    page.goto(f"{server.url}/#/patients/{patient['id']}")
    expect(page.locator(f"tr[data-session='{session['id']}']")).to_contain_text("rejected")
