"""The 3D view as a clinician sees it, in real Chromium with viser's real page:
the frame shows the arm and the targets, not viser's developer panel; full screen on
request; the replay opens in a new tab from a signed link."""

import re
import time

import numpy as np
from PIL import Image
from playwright.sync_api import expect

from backend.views.scene import BACKGROUND, BLUE, SKIN
from tests.browser import element_screenshot, screenshot, sign_in


def paused_kinematic_session(server, code: str) -> int:
    """A kinematic session paused after a few reaches: the scene holds still (software WebGL
    redrawing an animated arm would keep the page too busy to test), with a hand path."""
    api = server.api()
    patient = api.post("/api/patients", json={"code": code, "upper_arm_cm": 30}).json()
    body = {"task": "kinematic", "seed": 2, "speed": 20.0, "iterations": 40}
    session = api.post(f"/api/patients/{patient['id']}/sessions", json=body).json()
    api.post(f"/api/sessions/{session['id']}/start").raise_for_status()
    while api.get(f"/api/sessions/{session['id']}").json()["iteration"] < 4:
        time.sleep(0.1)
    api.post(f"/api/sessions/{session['id']}/pause").raise_for_status()
    return session["id"]


NOTICE = (200, 340)
"""Height and width of the frame's top-left corner that viser's software-rendering notice
covers (20 em wide, at 1 em from the corner)."""


def near(pixels: np.ndarray, colour, tolerance: float) -> np.ndarray:
    return np.linalg.norm(pixels - np.array(colour), axis=-1) <= tolerance


def shares(pixels: np.ndarray) -> dict[str, float]:
    """How much of the frame is each part of the scene, by colour (lit and shaded)."""
    r, g, b = (pixels[..., i] for i in range(3))
    return {
        "background": near(pixels, BACKGROUND, 4).mean(),
        "panel white": ((r >= 250) & (g >= 250) & (b >= 250)).mean(),
        "skin": (near(pixels, SKIN, 45) & (r > b + 25)).mean(),
        "prosthesis and torso": ((b > r + 15) & (r < 125) & (r > 40)).mean(),
        "blue target": near(pixels, BLUE, 70).mean(),
    }


def white_at_the_right_edge(pixels: np.ndarray) -> int:
    """Pure white pixels on the frame's last columns, below viser's folded panel bar and above
    the rounded corner: the white behind the scene's label, where the label runs past the
    frame's edge."""
    height = pixels.shape[0]
    edge = pixels[height // 4 : height - 8, -4:]
    return int((edge >= 250).all(axis=-1).sum())


def look_at_the_frame(page, frame_element, name: str) -> tuple[dict[str, float], np.ndarray]:
    """Screenshots of the frame until the scene has faded in; its colour shares and its pixels
    then."""
    # viser's desktop layout (on a phone the frame is drawn that wide and scaled down)
    laid_out = frame_element.evaluate("e => [e.offsetWidth, e.offsetHeight]")
    assert laid_out[0] >= 576 and laid_out[1] >= 400, laid_out
    box = frame_element.bounding_box()
    assert box["width"] <= page.viewport_size["width"], box  # and fits the window
    deadline = time.monotonic() + 60
    while True:
        path = element_screenshot(page, frame_element, name)
        pixels = np.asarray(Image.open(path).convert("RGB"), dtype=float)
        outside_notice = np.ones(pixels.shape[:2], dtype=bool)
        scale = min(1.0, box["width"] / laid_out[0])  # the notice is scaled with the frame
        outside_notice[: round(NOTICE[0] * scale), : round(NOTICE[1] * scale)] = False
        seen = shares(pixels[outside_notice])
        if seen["skin"] > 0.004 and seen["blue target"] > 0.0002:
            return seen, pixels
        assert time.monotonic() < deadline, seen
        time.sleep(1)


def test_the_embedded_view_shows_the_arm_not_the_developer_panel(page, server, real_3d_view):
    session_id = paused_kinematic_session(server, "P-3D")
    # Software WebGL: compiling the scene's shaders stalls the page for up to a minute on a
    # busy machine (measured: one screenshot took 55 s at a load average of 13).
    page.set_default_timeout(120_000)
    sign_in(page, server)
    page.goto(f"{server.url}/#/sessions/{session_id}")
    frame_element = page.locator("iframe.view3d-frame")
    expect(frame_element).to_be_visible()
    frame = page.frame_locator("iframe.view3d-frame")
    expect(frame.locator("canvas").first).to_be_attached(timeout=30_000)
    # Headless Chromium renders WebGL in software, and viser says so in a notice at the
    # frame's top left (a clinic PC with a graphics card never sees it); its corner is left
    # out of the count. Closing it would mean acting inside a frame that software WebGL
    # keeps too busy for Playwright.
    expect(frame.get_by_text("Software WebGL rendering detected")).to_be_visible(timeout=30_000)

    for width in (1280, 768, 390):  # the same page, narrowed to a tablet's, a phone's width
        if width != page.viewport_size["width"]:
            page.set_viewport_size({"width": width, "height": 900})
        seen, pixels = look_at_the_frame(page, frame_element, f"20-view3d-{width}")
        assert white_at_the_right_edge(pixels) == 0, width  # the label fits in the frame
        assert seen["background"] > 0.45, seen  # mostly the scene's own background
        assert seen["panel white"] < 0.06, seen  # the label and the folded panel bar
        assert seen["prosthesis and torso"] > 0.02, seen
        screenshot(page, f"21-live-with-view3d-{width}")

    page.get_by_role("button", name="Full screen").click()
    expect(page.locator(".view3d-body:fullscreen")).to_have_count(1)
    page.keyboard.press("Escape")


def test_the_replay_opens_in_a_new_tab_from_a_signed_link(page, server, context, watch):
    session_id = paused_kinematic_session(server, "P-REPLAY")
    sign_in(page, server)
    page.goto(f"{server.url}/#/sessions/{session_id}")
    with context.expect_page() as opened:
        page.get_by_role("button", name="Replay every reach (new tab)").click()
    replay = opened.value
    replay.on("console", lambda m: m.type == "error" and watch.console_errors.append(m.text))
    replay.wait_for_load_state()
    assert re.search(rf"/api/sessions/{session_id}/replay\?link=", replay.url)
    expect(replay.locator("canvas").first).to_be_attached(timeout=30_000)
    time.sleep(8)  # software WebGL: the first frames take seconds
    screenshot(replay, "22-replay")
