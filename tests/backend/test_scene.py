"""The 3D view: per-session scenes behind a signed URL, rendered in real headless Chromium."""

import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from backend.api.security import issue_link
from backend.views.scene import _wxyz_from_z_to
from tests.browser import launch

ARTIFACTS = Path(__file__).resolve().parents[2] / "artifacts"


def rotate(wxyz: np.ndarray, v: np.ndarray) -> np.ndarray:
    w, x, y, z = wxyz
    q = np.array([x, y, z])
    return v + 2 * np.cross(q, np.cross(q, v) + w * v)


@pytest.mark.parametrize("direction", [(0, 1, 0), (0, -0.3, 0.9), (0, 0, -1), (1, 1, 1)])
def test_segments_are_turned_from_z_onto_their_direction(direction):
    d = np.array(direction, dtype=float)
    np.testing.assert_allclose(
        rotate(_wxyz_from_z_to(d), np.array([0, 0, 1.0])), d / np.linalg.norm(d), atol=1e-12
    )


def kinematic_session(client, auth, patient, speed=2.0) -> dict:
    body = {"task": "kinematic", "seed": 3, "speed": speed, "iterations": 150}
    session = client.post(f"/api/patients/{patient['id']}/sessions", json=body, headers=auth).json()
    client.post(f"/api/sessions/{session['id']}/start", headers=auth)
    return session


def test_a_view_url_needs_a_signed_in_clinician_and_is_per_session(client, auth, patient):
    session = kinematic_session(client, auth, patient)
    assert client.get(f"/api/sessions/{session['id']}/view").status_code == 401
    view = client.get(f"/api/sessions/{session['id']}/view", headers=auth).json()
    scene = client.app.state.scene
    assert view["port"] == scene.port and scene.path(session["id"]) in view["url"]
    assert scene.view_key(session["id"]) != scene.view_key(session["id"] + 1)


def test_replay_opens_from_a_short_lived_signed_link_as_one_page(client, auth, patient, settings):
    session = kinematic_session(client, auth, patient, speed=200)
    while client.get(f"/api/sessions/{session['id']}", headers=auth).json()["iteration"] < 4:
        time.sleep(0.02)
    client.post(f"/api/sessions/{session['id']}/pause", headers=auth)
    replay_path = f"/api/sessions/{session['id']}/replay"
    assert client.get(replay_path, headers=auth).json()["code"] == "link-invalid"  # no header
    link = client.post(f"/api/sessions/{session['id']}/replay-link", headers=auth).json()
    assert link["url"].startswith(f"{replay_path}?link=") and link["expires_in"] == 300
    replay = client.get(link["url"])
    assert replay.status_code == 200 and "text/html" in replay.headers["content-type"]
    assert "__VISER_EMBED_DATA__" in replay.text and len(replay.text) > 50_000
    assert replay.headers["content-security-policy"].startswith("sandbox allow-scripts")

    token = link["url"].split("link=")[1]
    other = client.get(f"/api/sessions/{session['id'] + 1}/replay?link={token}")
    assert other.status_code == 401 and other.json()["code"] == "link-invalid"
    as_sign_in = client.get("/api/patients", headers={"Authorization": f"Bearer {token}"})
    assert as_sign_in.status_code == 401  # a link is never a sign-in
    expired = issue_link("replay", session["id"], 1, settings.signing_key(), minutes=-1)
    gone = client.get(f"{replay_path}?link={expired}")
    assert gone.status_code == 401 and gone.json()["code"] == "link-expired"


def screenshot(page, path: Path) -> np.ndarray:
    # software WebGL redraws the moving arm slowly on a busy machine (30 s was too short at a
    # load average of 15)
    page.screenshot(path=str(path), timeout=90_000)
    return np.asarray(Image.open(path).convert("RGB"), dtype=int)


def test_the_view_of_a_running_kinematic_session_renders_and_moves(client, auth, patient):
    from playwright.sync_api import sync_playwright

    session = kinematic_session(client, auth, patient, speed=1.5)
    scene = client.app.state.scene
    url = client.get(f"/api/sessions/{session['id']}/view", headers=auth).json()["url"]
    url = url.replace("testserver", "127.0.0.1")
    ARTIFACTS.mkdir(exist_ok=True)
    with sync_playwright() as p:
        browser = launch(p)
        page = browser.new_page(viewport={"width": 900, "height": 650})
        page.goto(url)
        deadline = time.monotonic() + 20
        while scene.watchers(session["id"]) == 0 and time.monotonic() < deadline:
            time.sleep(0.1)
        assert scene.watchers(session["id"]) == 1
        page.wait_for_selector("canvas", timeout=20_000)
        time.sleep(2.0)  # the scene fades in
        first = screenshot(page, ARTIFACTS / "3d-view.png")
        time.sleep(0.4)
        second = screenshot(page, ARTIFACTS / "3d-view-later.png")
        browser.close()
    drawn = (np.abs(first - 255).sum(axis=2) > 60).mean()
    assert drawn > 0.05, f"only {drawn:.1%} of the view is drawn"
    changed = (np.abs(first - second).sum(axis=2) > 30).mean()
    assert changed > 0.001, "two screenshots 0.4 s apart are identical: the arm did not move"
