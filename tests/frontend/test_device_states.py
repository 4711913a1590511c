"""The live page's device indicator while a real `synergyfit device` (a process, polling the
server as a device would) waits before Start, sends reaches, waits through a pause and
finishes: waiting counts as connected, a pause is not a lost device."""

import subprocess
import time

from playwright.sync_api import expect

from tests.browser import screenshot, sign_in, wait_for_points
from tests.helpers import device_command, device_env


def test_the_device_indicator_follows_a_real_synergyfit_device(page, server):
    api = server.api()
    patient = api.post("/api/patients", json={"code": "P-DEVICE-STATES"}).json()
    body = {"task": "connected", "iterations": 8}
    session = api.post(f"/api/patients/{patient['id']}/sessions", json=body).json()
    token = api.post(f"/api/sessions/{session['id']}/device-token").json()["token"]
    sign_in(page, server)
    page.goto(f"{server.url}/#/sessions/{session['id']}")
    indicator = page.locator(".device-indicator")
    expect(indicator).to_have_text("Device not connected yet: set it up below")

    command = device_command(server, session["id"], "--pace", "0.4", "--max-wait", "60")
    device = subprocess.Popen(
        command, env=device_env(token), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        expect(indicator).to_have_text("Device ready: press Start", timeout=20_000)
        expect(indicator).to_have_attribute("data-device", "ready")
        screenshot(page, "80-device-waiting-for-start")
        page.get_by_role("button", name="Start").click()
        expect(indicator).to_have_text("Device connected: reaches arriving")
        wait_for_points(page, "score", 2)

        page.get_by_role("button", name="Pause").click()
        expect(page.locator(".state-badge")).to_have_text("Paused")
        expect(indicator).to_have_text("Device ready: press Resume")
        time.sleep(7)  # longer than the 5 s of silence after which a running device is lost
        expect(indicator).to_have_text("Device ready: press Resume")
        expect(indicator).to_have_attribute("data-device", "ready")
        screenshot(page, "81-device-paused")

        page.get_by_role("button", name="Resume").click()
        expect(indicator).to_have_text("Device connected: reaches arriving")
        expect(page.locator(".state-badge")).to_have_text("Finished", timeout=30_000)
        _, stderr = device.communicate(timeout=30)
    finally:
        if device.poll() is None:
            device.kill()
            device.wait()
    assert device.returncode == 0, stderr
    assert wait_for_points(page, "score", 8) == 8
    screenshot(page, "82-device-finished")
