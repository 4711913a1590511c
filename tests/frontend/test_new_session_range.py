"""The new-session form's safe range and step: the server's limits and defaults, plain words
for a wider range, refusals next to their fields, and the session created with the range."""

import re

from playwright.sync_api import expect

from tests.browser import screenshot, sign_in
from tests.personalizer.sessions import sweep_csv


def test_the_new_session_form_sets_the_sessions_range_and_step(page, server, watch):
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-RANGE"}).json()
    limits = api.get("/api/safe-range").json()
    sign_in(page, server)
    page.goto(f"{server.url}/#/patients/{patient['id']}/sessions/new")
    expect(page.get_by_role("heading", name="New session for P-RANGE")).to_be_visible()

    low, high = page.get_by_label("Lowest θ"), page.get_by_label("Highest θ")
    step = page.get_by_label("Largest change a reach")
    expect(low).to_have_value(f"{limits['theta_min']:g}")
    expect(high).to_have_value(f"{limits['theta_max']:g}")
    expect(step).to_have_value(f"{limits['max_step']:g}")
    expect(low).to_have_attribute("min", f"{limits['hard_theta_min']:g}")
    expect(high).to_have_attribute("max", f"{limits['hard_theta_max']:g}")
    expect(step).to_have_attribute("max", f"{limits['hard_max_step']:g}")
    caution = page.locator(".safe-range .caution")
    expect(caution).to_be_hidden()
    usual = page.get_by_text(f"Usually {limits['theta_min']:g} to {limits['theta_max']:g};")
    below, above = high.bounding_box(), step.bounding_box()  # the range's words, by its θ
    assert below["y"] + below["height"] < usual.bounding_box()["y"] < above["y"]

    high.fill("3.5")
    page.get_by_role("button", name="Create session").click()
    expect(page.locator("[data-field='theta_max'] .field-error")).to_have_text("A θ from 0.5 to 3.")

    high.fill("2.8")
    step.fill("0.2")
    expect(caution).to_contain_text("have not been tried on most patients")
    expect(caution).to_contain_text("Watch the patient")
    page.get_by_role("radio", name="Another θ").check()
    page.get_by_label("Start θ").fill("2.6")
    expect(page.locator("[data-field='start_theta'] .hint").last).to_have_text(
        "Within the session’s safe range, 0.8 to 2.8."
    )
    page.get_by_label("Speed, reaches per second").fill("10")
    page.locator(".safe-range").scroll_into_view_if_needed()
    screenshot(page, "new-session-wider-range")
    page.get_by_role("button", name="Create session").click()
    expect(page).to_have_url(re.compile(r"#/sessions/\d+$"))
    session_id = int(page.url.rsplit("/", 1)[1])
    session = api.get(f"/api/sessions/{session_id}").json()
    assert (session["theta_min"], session["theta_max"], session["max_step"]) == (0.8, 2.8, 0.2)
    assert session["start_theta"] == 2.6


def test_an_imported_session_is_marked_as_imported(page, server, watch):
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-IMPORT"}).json()
    response = api.post(
        f"/api/patients/{patient['id']}/sessions/import",
        content=sweep_csv(theta_star=1.6).encode(),
        headers={"Content-Type": "text/csv"},
    )
    assert response.status_code == 201, response.text
    session = response.json()
    sign_in(page, server)
    page.goto(f"{server.url}/#/patients/{patient['id']}")
    row = page.locator("tr", has_text=f"Session {session['id']}")
    expect(row.first).to_contain_text("Imported (recorded elsewhere)")
    page.goto(f"{server.url}/#/sessions/{session['id']}")
    expect(page.locator(".subtitle")).to_contain_text("Imported (recorded elsewhere)")
    expect(page.locator(".subtitle")).to_contain_text("safe θ 0.8–2.4")
    expect(page.get_by_text("Finished").first).to_be_visible()
    screenshot(page, "imported-session")


def test_the_patient_and_comparison_charts_hold_every_sessions_range(page, server, watch):
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-WIDE"}).json()
    ids = []
    for top in (2.2, 2.8):  # the second recorded up to 2.8, past the usual 2.4
        thetas = [round(1.0 + (top - 1.0) * k / 59, 3) for k in range(60)]
        body = "theta,score\n" + "".join(f"{t},{100 - 40 * (t - 2.0) ** 2:.3f}\n" for t in thetas)
        answer = api.post(
            f"/api/patients/{patient['id']}/sessions/import",
            content=body.encode(),
            headers={"Content-Type": "text/csv"},
        )
        assert answer.status_code == 201, answer.text
        ids.append(answer.json()["id"])
    sign_in(page, server)
    page.goto(f"{server.url}/#/patients/{patient['id']}/compare/{ids[0]},{ids[1]}")
    expect(page.locator("figure[data-chart='compare-theta']")).to_contain_text(
        "inside the safe range 0.8–2.8"
    )
    screenshot(page, "compare-wider-range")
