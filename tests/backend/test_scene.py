"""The 3D view: per-session scenes behind a short-lived key of one clinician's sign-in, closed
when that sign-in ends, behind the same kind of headers as the API's; rendered in real headless
Chromium."""

import time
from collections.abc import Iterator
from contextlib import contextmanager
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import httpx
import jwt
import msgspec
import numpy as np
import pytest
import viser
from PIL import Image
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from backend.api.security import issue_link
from backend.clients.watchers import CAMERA
from backend.local.localserver import LocalServer
from backend.views import view_key
from backend.views.scene import _wxyz_from_z_to
from tests.browser import launch
from tests.helpers import poll_until, sign_in, sqlite_copy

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


def view_of(client, headers, session_id: int) -> dict:
    answer = client.get(f"/api/sessions/{session_id}/view", headers=headers)
    assert answer.status_code == 200, answer.text
    return answer.json()


@contextmanager
def open_viewer(port: int, path: str) -> Iterator[Any]:
    """A viewer's WebSocket as viser's page opens it."""
    url = f"ws://127.0.0.1:{port}{path}"
    with connect(url, subprotocols=[f"viser-v{viser.__version__}"], open_timeout=15) as viewer:
        # viser counts a viewer as connected once its camera is known
        viewer.send(msgspec.msgpack.encode({**CAMERA, "type": "ViewerCameraMessage"}))
        yield viewer


def watched_for_a_moment(scene, session_id: int) -> int:
    """The session's viewers a second after a viewer connected (0: it was refused)."""
    time.sleep(1.0)
    return scene.watchers(session_id)


def test_a_view_key_is_one_clinicians_for_one_session_for_minutes(client, auth, patient):
    session = kinematic_session(client, auth, patient)
    assert client.get(f"/api/sessions/{session['id']}/view").status_code == 401
    view = view_of(client, auth, session["id"])
    assert view["path"].startswith(f"/session/{session['id']}/") and view["path"] in view["url"]
    assert view["expires_in"] == view_key.MINUTES * 60
    claims = jwt.decode(view["path"].rsplit("/", 1)[1], options={"verify_signature": False})
    me = client.get("/api/auth/me", headers=auth).json()
    assert claims["sub"] == str(me["id"]) and claims["session"] == session["id"]
    lasts = claims["exp"] - datetime.now(UTC).timestamp()
    assert view_key.MINUTES * 60 - 30 < lasts <= view_key.MINUTES * 60
    scene = client.app.state.scene
    with open_viewer(scene.port, view["path"]):
        poll_until(lambda: scene.watchers(session["id"]) == 1, 15, "the viewer watching")


def test_a_key_of_another_session_an_expired_key_or_a_forged_one_opens_nothing(
    client, auth, patient, settings
):
    session = kinematic_session(client, auth, patient)
    scene = client.app.state.scene
    good = view_of(client, auth, session["id"])["path"].rsplit("/", 1)[1]
    me = client.get("/api/auth/me", headers=auth).json()
    claims = jwt.decode(good, options={"verify_signature": False})
    view = view_key.ViewKey(me["id"], session["id"], claims["sid"], claims["gen"])
    expired = view_key.issue(view, settings.signing_key(), minutes=-1)
    forged = jwt.encode({**claims, "exp": 2**33}, "x" * 48, algorithm="HS256")
    other = view_of(client, auth, session["id"])["path"].replace(
        f"/session/{session['id']}/", f"/session/{session['id'] + 1}/"
    )
    replay_link = issue_link("replay", session["id"], me["id"], settings.signing_key(), 5)
    for path in (
        f"/session/{session['id']}/{expired}",
        f"/session/{session['id']}/{forged}",
        f"/session/{session['id']}/{replay_link}",
        other,
        f"/session/{'9' * 5000}/{good}",
    ):
        with open_viewer(scene.port, path):
            assert watched_for_a_moment(scene, session["id"]) == 0, path[:80]


@pytest.mark.parametrize("end", ["sign-out", "deactivate"])
def test_an_open_viewer_closes_when_its_sign_in_ends_and_its_key_opens_no_more(
    client, auth, patient, end
):
    nurse = {"email": "nurse@clinic.example", "password": "a long nurse password"}
    made = client.post("/api/clinicians", json={**nurse, "display_name": "N"}, headers=auth)
    nurse_auth = sign_in(client, nurse["email"], nurse["password"])
    session = kinematic_session(client, auth, patient)
    scene = client.app.state.scene
    path = view_of(client, nurse_auth, session["id"])["path"]
    admins = view_of(client, auth, session["id"])["path"]
    with open_viewer(scene.port, path) as viewer, open_viewer(scene.port, admins):
        poll_until(lambda: scene.watchers(session["id"]) == 2, 15, "both viewers watching")
        if end == "sign-out":
            assert client.post("/api/auth/sign-out", headers=nurse_auth).status_code == 204
        else:
            change = {"active": False}
            answer = client.patch(f"/api/clinicians/{made.json()['id']}", json=change, headers=auth)
            assert answer.status_code == 200
        with pytest.raises(ConnectionClosed):
            while True:
                viewer.recv(timeout=15)
        assert scene.watchers(session["id"]) == 1  # the admin's viewer goes on
    with open_viewer(scene.port, path):
        assert watched_for_a_moment(scene, session["id"]) == 0


def test_the_view_address_is_the_configured_host_never_the_requests(client, auth, patient):
    session = kinematic_session(client, auth, patient)
    view = view_of(client, {**auth, "Host": "attacker.example"}, session["id"])
    assert "attacker.example" not in view["url"]
    port = client.app.state.scene.port
    assert view["url"].startswith(f"http://127.0.0.1:{port}/?websocket=ws://127.0.0.1:{port}/")


def test_the_viewer_port_answers_with_security_headers(client):
    port = client.app.state.scene.port
    for path, status in [
        ("/", 200),
        ("/no-such-file", 404),
        (f"/session/{'9' * 5000}/key", 404),  # no file has a name this long: not a 500
        (f"/{'%41' * 300}", 404),
        ("/a%00b", 404),
    ]:
        answer = httpx.get(f"http://127.0.0.1:{port}{path}", timeout=15)
        assert answer.status_code == status, path[:40]
        policy = answer.headers["content-security-policy"]
        assert "frame-ancestors http://*:8000 https://*:8000" in policy
        assert "object-src 'none'" in policy and "base-uri 'none'" in policy
        assert answer.headers["x-content-type-options"] == "nosniff"
        assert answer.headers["referrer-policy"] == "no-referrer"


def test_no_view_key_is_logged_even_at_debug(tmp_path, migrated_sqlite):
    sqlite_copy(migrated_sqlite, tmp_path)
    server = LocalServer(tmp_path, log_level="DEBUG").start()
    try:
        api = server.api()
        patient = api.post("/api/patients", json={"code": "KEY-001"}).json()
        body = {"task": "kinematic", "seed": 1, "speed": 5.0, "iterations": 20}
        session = api.post(f"/api/patients/{patient['id']}/sessions", json=body).json()
        view = api.get(f"/api/sessions/{session['id']}/view").json()
        key = view["path"].rsplit("/", 1)[1]
        with open_viewer(view["port"], view["path"]) as viewer:
            viewer.recv(timeout=15)
        httpx.get(f"http://127.0.0.1:{view['port']}{view['path']}", timeout=15)
    finally:
        server.stop()
    log = server.log.read_text()
    assert "DEBUG" in log  # the level was DEBUG
    assert key not in log and key.split(".")[2] not in log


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
