"""The signed decisions in the browser: the override dialog for a result that did not
converge, a wrong password that changes nothing, a rejection's reason, and a revocation that
gives the patient back the θ accepted before."""

import re

from playwright.sync_api import expect

from tests.browser import element_screenshot, screenshot, sign_in
from tests.helpers import ADMIN_PASSWORD, finished_connected


def test_override_dialog_signs_with_the_password_and_a_wrong_one_changes_nothing(
    page, server, watch
):
    watch.allow_http_errors.append((401, r"/api/sessions/\d+/accept$"))  # the wrong password
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-SIGN"}).json()
    session = finished_connected(api, {}, patient)
    theta = f"{session['result']['theta']:.3f}"
    sign_in(page, server)
    page.goto(f"{server.url}/#/sessions/{session['id']}")
    advice = "Consider a longer session before accepting it."
    expect(page.locator(".result")).to_contain_text(advice)  # while it awaits a decision
    page.get_by_role("button", name=f"Accept θ = {theta}…").click()
    dialog = page.get_by_role("dialog", name="Override: accept a result that did not converge?")
    expect(dialog).to_be_visible()
    expect(dialog).to_contain_text(f"“accepted θ = {theta} as the patient's personalized θ”")
    expect(dialog.locator(".sign-warning")).to_contain_text("overrides the verdict")
    expect(dialog.get_by_label("Why accept it anyway")).to_be_focused()
    confirm = dialog.get_by_role("button", name=f"Override and accept θ = {theta}")
    confirm.click()  # no reason yet: refused in the page, nothing sent
    expect(dialog.get_by_role("alert")).to_have_text("Write your reason first.")
    dialog.get_by_label("Why accept it anyway").fill("Patient prefers it; the curve is flat.")
    dialog.get_by_label("Your password, to sign").fill("not my password")
    element_screenshot(page, dialog, "decision-override")
    confirm.click()
    expect(dialog.get_by_role("alert")).to_contain_text("nothing was signed or changed")
    expect(dialog.get_by_label("Your password, to sign")).to_have_value("")
    expect(dialog.get_by_label("Your password, to sign")).to_be_focused()
    assert api.get(f"/api/sessions/{session['id']}").json()["accepted"] is None
    assert page.url.endswith(f"#/sessions/{session['id']}")  # still signed in
    dialog.get_by_label("Your password, to sign").fill(ADMIN_PASSWORD)
    confirm.click()
    expect(dialog).to_have_count(0)
    decided = page.locator(".decision.accepted")
    expect(decided).to_contain_text(f"θ {theta} is the patient’s personalized synergy")
    expect(decided.locator(".signature")).to_contain_text("Signed by Administrator")
    expect(decided.locator(".signature")).to_contain_text(
        "override: Patient prefers it; the curve is flat."
    )
    stored = api.get(f"/api/sessions/{session['id']}").json()
    assert stored["accepted"] is True and stored["signatures"][0]["override"] is True
    expect(page.locator(".result")).not_to_contain_text(advice)  # no advice once decided
    screenshot(page, "decision-accepted")

    page.get_by_role("button", name="Revoke acceptance…").click()
    dialog = page.get_by_role("dialog", name="Revoke this acceptance?")
    expect(dialog).to_contain_text(f"revoked the acceptance of θ = {theta}")
    dialog.get_by_label("Why revoke it").fill("Fitted with the wrong socket.")
    dialog.get_by_label("Your password, to sign").fill(ADMIN_PASSWORD)
    element_screenshot(page, dialog, "decision-revoke")
    dialog.get_by_role("button", name="Revoke the acceptance").click()
    revoked = page.locator(".decision.revoked")
    expect(revoked).to_contain_text("Accepted, then revoked")
    expect(revoked.locator(".signature")).to_have_count(2)
    expect(page.get_by_role("button", name="Revoke acceptance…")).to_have_count(0)
    assert api.get(f"/api/patients/{patient['id']}").json()["personalized_theta"] is None
    page.goto(f"{server.url}/#/patients/{patient['id']}")
    expect(page.locator(f"tr[data-session='{session['id']}']")).to_contain_text(
        "accepted, then revoked"
    )


def test_reject_dialog_needs_a_reason_and_cancel_changes_nothing(page, server):
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-REJECT"}).json()
    session = finished_connected(api, {}, patient)
    sign_in(page, server)
    page.goto(f"{server.url}/#/sessions/{session['id']}")
    page.get_by_role("button", name="Reject…").click()
    dialog = page.get_by_role("dialog", name="Reject this result?")
    dialog.get_by_role("button", name="Cancel").click()
    expect(dialog).to_have_count(0)
    page.get_by_role("button", name="Reject…").click()
    dialog = page.get_by_role("dialog", name="Reject this result?")
    expect(dialog).to_contain_text("“rejected: the result is not the patient's θ”")
    dialog.get_by_label("Why reject it").fill("The socket slipped from reach 3.")
    dialog.get_by_label("Your password, to sign").fill(ADMIN_PASSWORD)
    element_screenshot(page, dialog, "decision-reject")
    dialog.get_by_role("button", name="Reject the result").click()
    rejected = page.locator(".decision.rejected")
    expect(rejected).to_contain_text("the patient’s θ is unchanged")
    expect(rejected.locator(".signature")).to_contain_text(
        re.compile(r"reason: The socket slipped from reach 3\.$")
    )
    stored = api.get(f"/api/sessions/{session['id']}").json()
    assert stored["accepted"] is False
    assert stored["signatures"][0]["reason"] == "The socket slipped from reach 3."
