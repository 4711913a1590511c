"""The record of a real patient in the browser: the form's amputation, residual limb and
prosthesis fields with the server's own limits, the accepted θ sent to the prosthesis, and
the patient's page showing which θ the prosthesis has held since when."""

from playwright.sync_api import expect

from tests.browser import screenshot, sign_in
from tests.helpers import ADMIN_PASSWORD, finished_connected

SERIAL = "SE-2231-0457"


def test_the_patient_record_and_the_theta_on_the_prosthesis(page, server):
    api = server.api()
    sign_in(page, server)
    page.goto(f"{server.url}/#/patients/new")
    form = page.locator("form")
    expect(form).to_contain_text("acromion to the end of the residual limb (1–60 cm)")
    expect(form).to_contain_text("Shoulder to elbow (24–38 cm)")  # the server's limits
    expect(form).to_contain_text("Kinematic model (simulated arm and 3D view)")
    page.get_by_label("Code").fill("P-PROS")
    page.get_by_label("Side", exact=True).select_option("left")
    page.get_by_label("Level", exact=True).select_option("transhumeral")
    page.get_by_label("Residual limb, cm").fill("15")  # short, and accepted
    page.get_by_label("Model", exact=True).fill("Elbow E2")
    page.get_by_label("Serial number").fill(SERIAL)
    page.get_by_role("button", name="Create patient").click()
    expect(page.get_by_role("heading", name="Patient P-PROS")).to_be_visible()
    record = page.locator("dl.record")
    expect(record).to_contain_text("Left, transhumeral")
    expect(record).to_contain_text("15.0 cm")
    expect(record).to_contain_text(f"Elbow E2, serial {SERIAL}")
    patient = next(p for p in api.get("/api/patients").json() if p["code"] == "P-PROS")

    session = finished_connected(api, {}, patient)
    body = {"password": ADMIN_PASSWORD, "override_reason": "flat curve"}
    accepted = api.post(f"/api/sessions/{session['id']}/accept", json=body).json()
    theta = f"{accepted['personalized_theta']:.3f}"
    page.goto(f"{server.url}/#/sessions/{session['id']}")
    page.get_by_role("button", name=f"Send θ = {theta} to the prosthesis").click()
    expect(page.locator(".configure-status")).to_contain_text(f"Sent to prosthesis {SERIAL}")
    token = api.post(f"/api/sessions/{session['id']}/device-token").json()["token"]
    device = {"Authorization": f"Bearer {token}"}
    message = api.get(f"/api/sessions/{session['id']}/configure", headers=device).json()
    acknowledgement = {"configuration": message["configuration"], "serial": SERIAL}
    api.post(
        f"/api/sessions/{session['id']}/configured", json=acknowledgement, headers=device
    ).raise_for_status()

    page.goto(f"{server.url}/#/patients/{patient['id']}")
    history = page.locator(".prosthesis-history")
    expect(history.locator("tbody tr")).to_have_count(1)
    row = history.locator("tbody tr").first
    expect(row).to_contain_text(theta)
    expect(row).to_contain_text(SERIAL)
    expect(row).to_contain_text("(now)")
    expect(row).to_contain_text(f"session {session['id']}")
    expect(page.locator(".current-theta")).to_contain_text("not converged")
    screenshot(page, "patient-record")
