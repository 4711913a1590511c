"""The new-session form's method list: every method the server offers shows its own
description and its own settings when chosen, whatever their kind (a number, a list, a
switch), with no error in the browser; the recommended method's settings are named in words."""

from playwright.sync_api import expect

from tests.browser import sign_in


def test_every_method_shows_its_own_settings(page, server, watch):
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-METHODS"}).json()
    methods = api.get("/api/personalizers").json()
    kinds = {s["kind"] for m in methods for s in m["settings"]}
    assert {"number", "numbers", "other"} <= kinds  # the list has every kind this test reads
    sign_in(page, server)
    page.goto(f"{server.url}/#/patients/{patient['id']}/sessions/new")
    page.get_by_text("Advanced: the method and its settings").click()
    chooser = page.get_by_label("Method", exact=True)
    fields = page.locator(".personalizer .settings-grid [data-field]")
    for method in methods:  # "other" settings among them, not last
        chooser.select_option(method["name"])
        expect(page.locator(".method-description")).to_have_text(method["description"])
        names = [f"personalizer_settings.{s['name']}" for s in method["settings"]]
        expect(fields).to_have_count(len(names))
        assert [f.get_attribute("data-field") for f in fields.all()] == names, method["name"]
        for setting in method["settings"]:
            if isinstance(setting["default"], bool):  # a switch reads as one, fixed
                shown = page.locator(f"[data-field='personalizer_settings.{setting['name']}']")
                expect(shown.locator(".static")).to_have_text("on" if setting["default"] else "off")


def test_the_recommended_methods_settings_are_named_in_words(page, server, watch):
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-METHOD-WORDS"}).json()
    method = next(m for m in api.get("/api/personalizers").json() if m["default"])
    sign_in(page, server)
    page.goto(f"{server.url}/#/patients/{patient['id']}/sessions/new")
    page.get_by_text("Advanced: the method and its settings").click()
    expect(page.get_by_label("Method", exact=True)).to_have_value(method["name"])
    for setting in method["settings"]:
        shown = page.locator(f"[data-field='personalizer_settings.{setting['name']}']")
        label = shown.locator("label, .label").first.inner_text()
        assert label.strip().lower() != setting["name"].replace("_", " "), label  # not its code
