"""The hold box on the live page while reaches arrive: it keeps the focus and what is being
typed, and each hold button sends the θ it shows; the method's mode reads Held, then Ended."""

import re

from playwright.sync_api import expect

from tests.browser import points, sign_in, wait_for_points


def test_typing_a_hold_value_while_reaches_arrive_keeps_it_and_holds_it(page, server):
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-TYPE"}).json()
    body = {"task": "simulated", "subject": "B", "seed": 5, "speed": 6, "iterations": 150}
    session = api.post(f"/api/patients/{patient['id']}/sessions", json=body).json()
    sign_in(page, server)
    page.goto(f"{server.url}/#/sessions/{session['id']}")
    page.get_by_role("button", name="Start").click()
    wait_for_points(page, "score", 3)

    box = page.get_by_label("or at (0.8 to 2.4)")
    expect(box).to_have_value("")  # never pre-filled with a θ that is stale a reach later
    box.click()
    before = points(page, "score")
    page.keyboard.type("1.55", delay=400)  # at a normal pace: reaches arrive meanwhile
    assert points(page, "score") > before, "no reach arrived while typing"
    expect(box).to_be_focused()
    expect(box).to_have_value("1.55")
    page.get_by_role("button", name="Hold there").click()
    expect(page.locator("#held-status")).to_have_text(re.compile(r"^θ held at 1\.550"))
    assert api.get(f"/api/sessions/{session['id']}").json()["held_theta"] == 1.55
    expect(page.locator(".big-number.mode")).to_have_text("Held")  # not "Exploring"

    page.get_by_role("button", name="Release θ").click()
    shown = page.get_by_role("button", name=re.compile(r"^Hold θ at \d\.\d{3}$"))
    expect(shown).to_be_visible()
    with page.expect_request(re.compile(r"/hold$")) as sent:
        # read the label and click in one step: a reach may change the label any moment
        label = shown.evaluate("b => { const label = b.textContent; b.click(); return label }")
    value = float(label.removeprefix("Hold θ at "))
    assert sent.value.post_data_json == {"theta": value}  # the θ it showed, not "the current"
    expect(page.locator("#held-status")).to_have_text(re.compile(rf"^θ held at {value:.3f}"))
    assert api.get(f"/api/sessions/{session['id']}").json()["held_theta"] == value
    api.post(f"/api/sessions/{session['id']}/stop").raise_for_status()
    expect(page.locator(".big-number.mode")).to_have_text("Ended")
