"""The administration screens, for admins: clinicians and the audit log."""

import os
import re
import subprocess

import httpx
from playwright.sync_api import expect

from backend.local.localserver import Clinic, synergyfit_command
from tests.browser import screenshot, sign_in
from tests.helpers import ADMIN_PASSWORD, CLINIC_ZONE, finished_connected


def signs_in(server, email: str, password: str) -> bool:
    answer = httpx.post(
        f"{server.url}/api/auth/token", data={"username": email, "password": password}
    )
    return answer.status_code == 200


def test_an_admin_adds_deactivates_and_resets_a_clinician(page, server, watch):
    sign_in(page, server)
    expect(page.locator("#clinic-zone")).to_have_text(f"Times: {CLINIC_ZONE}")
    brand, out = (page.locator(s).bounding_box() for s in (".brand", "#sign-out"))
    assert abs(brand["y"] + brand["height"] / 2 - out["y"] - out["height"] / 2) < 8  # one row
    page.get_by_role("link", name="Clinicians").click()
    expect(page.get_by_role("heading", name="Clinicians")).to_be_visible()
    watch.allow_http_errors.append((422, r"/api/clinicians$"))
    page.get_by_role("button", name="Add clinician").click()  # each empty field says so
    expect(page.locator("[data-field='display_name'] .field-error")).to_have_text("Required.")
    page.get_by_label("Name").fill("Dr Ada Grey")
    page.get_by_label("Email").fill("ada@clinic.example")
    page.get_by_label("First password").fill("first password 1")
    page.get_by_role("button", name="Add clinician").click()
    expect(page.locator("p.count")).to_have_text("Dr Ada Grey can now sign in.")
    row = page.locator("tr", has_text="ada@clinic.example")
    expect(row).to_contain_text("Active")
    assert signs_in(server, "ada@clinic.example", "first password 1")

    row.get_by_role("button", name="Deactivate").click()
    expect(row).to_contain_text("Deactivated")
    assert not signs_in(server, "ada@clinic.example", "first password 1")
    row.get_by_role("button", name="Reactivate").click()
    expect(row).to_contain_text("Active")
    row.get_by_label("New password for Dr Ada Grey").fill("second password 2")
    row.get_by_role("button", name="Set").click()
    expect(page.locator("p.count")).to_contain_text("A new password is set for Dr Ada Grey")
    assert signs_in(server, "ada@clinic.example", "second password 2")
    expect(page.locator("tr", has_text="(you)")).to_contain_text("You cannot deactivate yourself")
    screenshot(page, "50-clinicians")

    page.get_by_role("link", name="Audit log").click()
    expect(page.get_by_role("heading", name="Audit log")).to_be_visible()
    page.get_by_label("What").select_option(label="Set a new password")
    rows = page.locator("table.audit tbody tr")
    expect(rows).to_have_count(1)
    expect(rows.first).to_contain_text("Administrator")
    expect(rows.first).to_contain_text(re.compile(r"clinician id \d+"))  # fields, not JSON
    expect(rows.first).not_to_contain_text("{")
    page.get_by_label("What").select_option(label="Anything")
    page.get_by_label("Who").select_option(label="Dr Ada Grey")
    expect(rows.first).to_contain_text("Signed in")
    expect(page.locator("table.audit")).not_to_contain_text("Set a new password")
    screenshot(page, "51-audit-log")


def test_a_clinician_sees_no_administration(page, server, watch):
    watch.allow_http_errors.append((403, r"/api/clinicians$"))
    server.api().post(
        "/api/clinicians",
        json={"email": "bo@clinic.example", "display_name": "Bo", "password": "bo's password"},
    ).raise_for_status()
    page.goto(f"{server.url}/#/patients")
    page.get_by_label("Email").fill("bo@clinic.example")
    page.get_by_label("Password").fill("bo's password")
    page.get_by_role("button", name="Sign in").click()
    expect(page.get_by_role("heading", name="Patients")).to_be_visible()
    expect(page.get_by_role("link", name="Clinicians")).to_be_hidden()
    page.goto(f"{server.url}/#/clinicians")
    expect(page.get_by_role("alert")).to_contain_text("Your account is not allowed to do this")


def test_one_email_and_password_in_two_clinics_asks_for_the_clinic(page, server, watch):
    """The clinic is asked for only when the email and password open accounts in two clinics,
    and the chosen one is signed in to."""
    watch.allow_http_errors.append((409, r"/api/auth/token$"))
    south_admin, south_password = "admin@west.example", "west admin's password"
    env = {**os.environ, "SYNERGYFIT_ADMIN_PASSWORD": south_password}
    add = ["clinic", "add", "West clinic", "--admin-email", south_admin]
    add += ["--database-url", server.database_url]
    subprocess.run([*synergyfit_command(), *add], env=env, check=True, capture_output=True)
    west = Clinic(server.url, south_admin, south_password)
    cy = {"email": "cy@two.example", "display_name": "Dr Cy", "password": "one password for both"}
    for api in (server.api(), west.http):
        api.post("/api/clinicians", json=cy).raise_for_status()

    page.goto(f"{server.url}/#/patients")
    clinic = page.get_by_label("Clinic", exact=True)
    expect(clinic).to_be_hidden()
    page.get_by_label("Email").fill(cy["email"])
    page.get_by_label("Password").fill(cy["password"])
    page.get_by_role("button", name="Sign in").click()
    expect(page.get_by_role("alert")).to_contain_text("more than one clinic")
    expect(clinic).to_be_visible()
    expect(clinic.locator("option")).to_have_count(2)
    names = clinic.locator("option").all_inner_texts()
    assert names == sorted(names) and "West clinic" in names
    expect(clinic).to_have_value(clinic.locator("option").first.get_attribute("value"))
    screenshot(page, "52-sign-in-which-clinic")
    clinic.select_option(label="West clinic")
    page.get_by_role("button", name="Sign in").click()
    expect(page.get_by_role("heading", name="Patients")).to_be_visible()
    expect(page.locator("#clinic-name")).to_have_text("West clinic")  # where they work now
    me = page.evaluate(
        """async () => (await fetch("/api/auth/me", {headers: {Authorization:
        `Bearer ${sessionStorage.getItem("synergyfit.token")}`}})).json()"""
    )
    assert (me["email"], me["display_name"]) == (cy["email"], "Dr Cy")
    assert me["clinic_id"] == west.call("GET", "/api/auth/me")["clinic_id"]


def test_the_audit_log_says_each_entrys_detail_in_words(page, server, watch):
    """An entry's detail reads as words: why a session ended, its verdict, an override, what
    was exported; not the codes the service stores ("end reason planned", "not-converged")."""
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-AUDIT-WORDS"}).json()
    session = finished_connected(api, {}, patient, reaches=8)
    signed = {"password": ADMIN_PASSWORD, "override_reason": "a short session"}
    api.post(f"/api/sessions/{session['id']}/accept", json=signed).raise_for_status()
    api.get(f"/api/sessions/{session['id']}/report.pdf").raise_for_status()
    sign_in(page, server)
    expect(page.get_by_role("heading", name="Patients")).to_be_visible()
    page.goto(f"{server.url}/#/audit")
    page.get_by_label("Patient").select_option(label="P-AUDIT-WORDS")
    rows = page.locator("table.audit tbody tr")
    finished = rows.filter(has_text="A session finished")
    expect(finished).to_have_count(1)  # the filtered answer is shown, not every patient's
    expect(finished).to_contain_text("ended: the planned reaches were done")
    expect(finished).to_contain_text("verdict not converged")
    accepted = rows.filter(has_text="Accepted a result")
    expect(accepted).to_contain_text("recommended θ")
    expect(accepted).to_contain_text("an override")
    expect(rows.filter(has_text="Exported or printed")).to_contain_text("as PDF · of the session")
    for code in ("end reason", "not-converged", "override true", "format pdf"):
        expect(page.locator("table.audit")).not_to_contain_text(code)
