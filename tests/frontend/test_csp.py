"""The dashboard runs under the service's Content-Security-Policy (no inline script, frames
only from the 3D view's port) without a single violation."""

from playwright.sync_api import expect

from tests.browser import sign_in

REPORT_VIOLATIONS = """
window.violations = [];
document.addEventListener("securitypolicyviolation", (event) =>
  window.violations.push(`${event.violatedDirective} ${event.blockedURI}`));
"""


def test_the_live_view_and_its_3d_frame_raise_no_policy_violation(page, server):
    page.add_init_script(REPORT_VIOLATIONS)
    first = page.goto(f"{server.url}/")
    policy = first.headers["content-security-policy"]
    assert "script-src 'self'" in policy and "frame-ancestors 'none'" in policy
    assert "unsafe-inline" not in policy
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-CSP"}).json()
    body = {"task": "simulated", "iterations": 20, "speed": 20}
    session = api.post(f"/api/patients/{patient['id']}/sessions", json=body).json()
    sign_in(page, server)
    expect(page.get_by_role("heading", name="Patients")).to_be_visible()
    page.goto(f"{server.url}/#/sessions/{session['id']}")
    expect(page.locator(".stream-status")).to_have_text("Live data")
    expect(page.locator("[data-panel='view3d'] iframe")).to_be_visible()
    api.post(f"/api/sessions/{session['id']}/start")
    expect(page.locator(".state-badge")).to_have_text("Finished", timeout=30_000)
    assert page.evaluate("window.violations") == []
