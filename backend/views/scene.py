"""The 3D view (viser): the seated patient's arm, both targets and the latest reach.

One `ViserServer` lives in the app's lifespan. Sessions are kept apart with **per-client
scenes**: a viewer opens the viser page with ``?websocket=ws://host:port/session/<id>/<key>``
(the dashboard gets that address from ``GET /api/sessions/{id}/view``); on connect the scene
for that session is built in the client's own scene (`client.scene`), so two viewers of two
sessions never see each other's nodes, and the global scene stays empty. The viser port has
no sign-in of its own: the key (`view_key`) is minted for one clinician's sign-in and one
session, opens a viewer for a few minutes only, and an open viewer is closed when that sign-in
is revoked (signed out, deactivated, reactivated, password reset), in whichever process.
Every HTTP answer of the viser port carries security headers of its own (`viewer_headers`):
its page may be framed by the dashboard only.

Nodes are created once per viewer (`ArmScene`) under ``/session/<id>/…`` and afterwards only
moved (``position``, ``wxyz``, ``points``, label text), grouped in ``client.atomic()``.
Each recorded reach with a trajectory is animated at its real speed, or faster when the
session runs faster than real time; between reaches the arm rests at the start. A reach
without a trajectory (a device that sends none) shows the targets and a ring of the
reported end error around the end target. A reach's event carries what the scene shows of
it (`events.scene_reach`, its trajectory and the session's speed): the scene reads no row
for it. What the view keeps of a session goes when its last viewer leaves and when the
session ends.
"""

import asyncio
import re
import threading
import time
from typing import Any
from urllib.parse import unquote, urlsplit

import numpy as np
import viser
import viser.infra._infra as viser_infra
from sqlalchemy.orm import Session, sessionmaker
from websockets.http11 import Response

import storage
from backend.live import revocation
from backend.live.fanout import Event
from backend.views import view_key
from backend.views.view_key import ViewKey
from personalizer.kinematic import (
    COMPLETION_RADIUS_M,
    END_TARGET,
    SHOULDER,
    SIDE_X,
    START_TARGET,
    Arm,
    elbow_position,
    hand_position,
    start_posture,
)
from storage import FittingSession, Iteration

FPS = 30
SESSION_ID = re.compile(r"[1-9][0-9]{0,9}")
"""A session id in a viewer's path: ten ASCII digits at most (a longer one is no session)."""
SKIN, PROSTHESIS, HAND = (222, 184, 160), (90, 110, 130), (40, 50, 60)
TORSO, SEAT = (120, 130, 150), (80, 80, 90)
RED, BLUE, PATH = (220, 40, 40), (40, 90, 220), (255, 170, 0)
BACKGROUND = (232, 238, 243)
"""A pale blue-grey behind the scene: the arm reads against it, and so does any pixel that
is not scene (tests/frontend/test_view3d.py tells the two apart by colour)."""


def _wxyz_from_z_to(direction: np.ndarray) -> np.ndarray:
    """The rotation taking +z to `direction` (viser cylinders lie along their local z)."""
    d = direction / np.linalg.norm(direction)
    axis = np.cross([0.0, 0.0, 1.0], d)
    s, c = np.linalg.norm(axis), d[2]
    if s < 1e-9:
        return np.array([1.0, 0, 0, 0]) if c > 0 else np.array([0.0, 1, 0, 0])
    half = np.arctan2(s, c) / 2
    return np.concatenate([[np.cos(half)], np.sin(half) * axis / s])


def _ring(centre: np.ndarray, radius: float, n: int = 48) -> np.ndarray:
    """Line segments (n, 2, 3) of a circle in the sagittal (y, z) plane."""
    a = np.linspace(0, 2 * np.pi, n + 1)
    points = centre + radius * np.stack([np.zeros_like(a), np.cos(a), np.sin(a)], axis=1)
    return np.stack([points[:-1], points[1:]], axis=1)


class ArmScene:
    """One viewer's nodes for one session; created once, then only moved."""

    def __init__(self, scene: Any, root: str, arm: Arm, title: str) -> None:
        self.arm = arm
        self.title = title
        self.scene = scene
        scene.set_up_direction("+y")
        scene.set_background_image(np.full((2, 2, 3), BACKGROUND, dtype=np.uint8), format="png")
        scene.add_box(f"{root}/torso", TORSO, (0.34, 0.55, 0.2), position=(0.0, 0.95, -0.02))
        scene.add_box(f"{root}/seat", SEAT, (0.5, 0.06, 0.45), position=(0.0, 0.47, 0.0))
        scene.add_icosphere(f"{root}/head", 0.1, (222, 184, 160), position=(0.0, 1.42, 0.0))
        scene.add_icosphere(f"{root}/targets/start", 0.02, RED, position=START_TARGET)
        scene.add_icosphere(f"{root}/targets/end", 0.02, BLUE, position=END_TARGET)
        scene.add_line_segments(
            f"{root}/targets/completion",
            _ring(END_TARGET, COMPLETION_RADIUS_M),
            BLUE,
            thickness=0.002,
        )
        self.end_error = scene.add_line_segments(
            f"{root}/end_error", _ring(END_TARGET, 0.001), PATH, thickness=0.003, visible=False
        )
        self.shoulder = scene.add_icosphere(f"{root}/arm/shoulder", 0.035, SKIN)
        self.upper_arm = scene.add_cylinder(f"{root}/arm/upper_arm", 0.03, arm.upper_arm_m, SKIN)
        self.elbow = scene.add_icosphere(f"{root}/arm/elbow", 0.03, PROSTHESIS)
        self.forearm = scene.add_cylinder(
            f"{root}/arm/forearm", 0.025, arm.forearm_m, PROSTHESIS, material="toon3"
        )
        self.hand = scene.add_icosphere(f"{root}/arm/hand", 0.03, HAND)
        self.path = scene.add_line_segments(
            f"{root}/path", np.zeros((1, 2, 3)), PATH, thickness=0.004
        )
        # Under the reach, in front of the knees: read with the arm, never over it.
        self.label = scene.add_label(
            f"{root}/label", title, position=(SIDE_X, 0.72, 0.4), font_screen_scale=1.4
        )
        self.rest()

    def rest(self) -> None:
        """The arm at the start posture, hand on the start target."""
        alpha0, phi0 = start_posture(self.arm)
        self.pose(SHOULDER, alpha0, phi0)

    def pose(self, shoulder: np.ndarray, alpha: float, phi: float) -> None:
        """Shoulder joint at `shoulder` (it moves when the girdle compensates), angles α, φ."""
        offset = shoulder - SHOULDER
        elbow = elbow_position(self.arm, np.array(alpha)) + offset
        hand = hand_position(self.arm, np.array(alpha), np.array(phi)) + offset
        self.shoulder.position = shoulder
        self.elbow.position = elbow
        self.hand.position = hand
        self.upper_arm.position = (shoulder + elbow) / 2
        self.upper_arm.wxyz = _wxyz_from_z_to(elbow - shoulder)
        self.forearm.position = (elbow + hand) / 2
        self.forearm.wxyz = _wxyz_from_z_to(hand - elbow)

    def show(self, iteration: dict[str, Any]) -> None:
        """The latest reach's path (or end-error ring) and the label."""
        score = iteration.get("score")
        # Two short lines: a phone's frame is drawn 600 px wide, and one line ran past it.
        outcome = "failed, repeated" if score is None else f"score {score:.0f}"
        self.label.text = (
            f"{self.title}\nreach {iteration['index']} · θ = {iteration['theta']:.3f} · {outcome}"
        )
        trajectory = iteration.get("trajectory")
        error = iteration.get("end_error_cm")
        if trajectory:
            hand = np.asarray(trajectory["hand"], dtype=float)
            self.path.points = np.stack([hand[:-1], hand[1:]], axis=1)
        self.end_error.visible = not trajectory and error is not None
        if not trajectory and error is not None:
            self.end_error.points = _ring(END_TARGET, max(error, 0.1) / 100)


def frame_camera(server: viser.ViserServer) -> None:
    """Everyone looks at the arm from its side, across the sagittal plane, close enough that
    the shoulder, the hand path and both targets fill the view."""
    camera = server.initial_camera
    camera.position = (SIDE_X + 1.5, 1.2, 0.32)
    camera.look_at = (SIDE_X - 0.05, 1.0, 0.14)
    camera.up = (0.0, 1.0, 0.0)
    camera.fov = np.radians(45.0)  # viser's 75° would show the whole room


def viewer_headers(api_port: int) -> dict[str, str]:
    """The viser port's security headers. Its page is viser's self-contained one (inline
    scripts that decompress more inline code, a WebAssembly module, code evaluated from
    strings), so scripts may be inline and evaluated here, and styles inline, as they may not
    on the API's port; the page shows no text of ours as HTML. It connects to its own port only,
    loads nothing from elsewhere, and only a page of the API's port (the dashboard) may frame
    it (``frame-ancestors``: browsers ignore the older ``X-Frame-Options`` when it is set, and
    that header cannot name another port)."""
    return {
        "Content-Security-Policy": "; ".join(
            (
                "default-src 'self'",
                "script-src 'self' 'unsafe-inline' 'unsafe-eval' 'wasm-unsafe-eval'",
                "style-src 'self' 'unsafe-inline'",
                "img-src 'self' data: blob:",
                "font-src 'self' data:",
                "worker-src 'self' blob:",
                "connect-src 'self' data: blob:",
                "object-src 'none'",
                "base-uri 'none'",
                "form-action 'none'",
                f"frame-ancestors http://*:{api_port} https://*:{api_port}",
            )
        ),
        "X-Content-Type-Options": "nosniff",
        "Referrer-Policy": "no-referrer",
        "Cache-Control": "no-store",
    }


def answer_with_headers(headers: dict[str, str]) -> None:
    """Every HTTP answer viser's server builds (its page, its 404s) gets `headers`: viser
    makes them with `websockets.http11.Response` by name in its server module, and offers no
    hook of its own (viser 1.1; tests/backend/test_scene.py pins this)."""

    def response(status, reason, answer_headers, body=b""):
        for name, value in headers.items():
            answer_headers[name] = value
        return Response(status, reason, answer_headers, body)

    viser_infra.Response = response


NAME_MAX = 255
"""The longest file name (bytes) the file system takes: viser looks an HTTP request's path up
as a file, and a longer segment raised (ENAMETOOLONG) through its lookup: a 500."""


def unquoted_path(path: str) -> str:
    """viser's own URL-decoding of a request's path (`urllib.parse.unquote`, by name in its
    server module; tests/backend/test_scene.py pins this), with each segment too long to be a
    file name made one that is no file, so viser answers its 404."""
    return "/".join(
        "~" if len(part.encode(errors="surrogatepass")) > NAME_MAX else part
        for part in unquote(path).split("/")
    )


class SceneView:
    """The viser server and the scenes of everyone watching a session."""

    def __init__(
        self,
        host: str,
        port: int,
        key: str,
        open_db: sessionmaker[Session],
        api_port: int,
    ) -> None:
        self._key = key
        self._open_db = open_db
        answer_with_headers(viewer_headers(api_port))
        viser_infra._url_unquote = unquoted_path
        self.server = viser.ViserServer(host=host, port=port, verbose=False)
        self.port = self.server.get_port()  # viser moves to the next free port silently
        self._scenes: dict[int, dict[int, tuple[viser.ClientHandle, ArmScene]]] = {}
        self._grants: dict[int, tuple[revocation.Grant, ...]] = {}
        """client id → the grants its viewer was opened with"""
        self._generation: dict[int, int] = {}
        self._lock = threading.Lock()
        frame_camera(self.server)
        # A clinician watches the arm: viser's developer panel (connection, scene tree,
        # dev settings) starts folded to its title bar.
        self.server.gui.configure_theme(
            control_width="small", show_logo=False, show_share_button=False
        )
        self.server.gui.main_panel.minimize()
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)

    def path(self, view: ViewKey) -> str:
        """The viewer's path for `view`, with a key that opens it for `view_key.MINUTES`."""
        return f"/session/{view.session_id}/{view_key.issue(view, self._key)}"

    def _connection(self, client_id: int) -> Any:
        # viser does not hand the connection to callbacks; its live connections are keyed by
        # client id (viser 1.1). tests/backend/test_scene.py pins this.
        return self.server._websock_server._live_connections.get(client_id)

    def _requested(self, client: viser.ClientHandle) -> ViewKey | None:
        connection = self._connection(client.client_id)
        if connection is None:
            return None
        parts = urlsplit(connection.request.path).path.strip("/").split("/")
        if len(parts) != 3 or parts[0] != "session" or not SESSION_ID.fullmatch(parts[1]):
            return None
        return view_key.read(parts[2], int(parts[1]), self._key)

    def _connect(self, client: viser.ClientHandle) -> None:
        view = self._requested(client)
        if view is None:
            client.add_notification(
                "No session", "This address has expired: open the 3D view from the dashboard."
            )
            return
        with self._open_db() as db:
            info = session_info(db, view.session_id) if view_key.still_valid(db, view) else None
        if info is None:
            client.add_notification(
                "No session", "This sign-in has ended: open the 3D view from the dashboard."
            )
            return
        arm, title, latest = info
        with client.atomic():
            scene = ArmScene(client.scene, f"/session/{view.session_id}", arm, title)
            if latest is not None:
                scene.show(latest)
        with self._lock:
            self._scenes.setdefault(view.session_id, {})[client.client_id] = (client, scene)
            self._grants[client.client_id] = (
                revocation.clinician(view.clinician_id),
                revocation.sign_in(view.token_id),
            )

    def revoked(self, grant: revocation.Grant) -> None:
        """Close every viewer opened with `grant` (any thread): its scene stops at once, and
        viser's page, reconnecting with the same key, is refused."""
        with self._lock:
            closing = [client_id for client_id, grants in self._grants.items() if grant in grants]
        loop = self.server._websock_server._background_event_loop
        for client_id in closing:
            self._forget(client_id)
            connection = self._connection(client_id)
            if connection is not None and loop is not None:
                asyncio.run_coroutine_threadsafe(connection.close(), loop)

    def _disconnect(self, client: viser.ClientHandle) -> None:
        self._forget(client.client_id)

    def _forget(self, client_id: int) -> None:
        with self._lock:
            self._grants.pop(client_id, None)
            for session_id, viewers in list(self._scenes.items()):
                viewers.pop(client_id, None)
                if not viewers:
                    del self._scenes[session_id]

    def watchers(self, session_id: int) -> int:
        with self._lock:
            return len(self._scenes.get(session_id, {}))

    def reach(self, session_id: int, iteration: dict[str, Any], duration_s: float) -> None:
        """Show a recorded reach to its watchers (any thread); animates in the background."""
        with self._lock:
            viewers = list(self._scenes.get(session_id, {}).values())
            if not viewers:
                return
            generation = self._generation.get(session_id, 0) + 1
            self._generation[session_id] = generation
        for client, scene in viewers:
            with client.atomic():
                scene.show(iteration)
        if iteration.get("trajectory"):
            threading.Thread(
                target=self._animate,
                daemon=True,
                args=(session_id, generation, viewers, iteration, duration_s),
            ).start()

    def _animate(self, session_id, generation, viewers, iteration, duration_s) -> None:
        trajectory = iteration["trajectory"]
        shoulder = np.asarray(
            trajectory.get("shoulder_position") or [SHOULDER] * len(trajectory["t"]), dtype=float
        )
        alpha, phi = np.asarray(trajectory["shoulder"]), np.asarray(trajectory["elbow"])
        frames = max(2, int(duration_s * FPS))
        for k in np.linspace(0, len(alpha) - 1, frames).round().astype(int):
            if self._generation.get(session_id) != generation:
                return  # a newer reach took over, or the session ended
            for client, scene in viewers:
                with client.atomic():
                    scene.pose(shoulder[k], alpha[k], phi[k])
            time.sleep(duration_s / frames)
        time.sleep(min(0.3, duration_s / 3))
        if self._generation.get(session_id) == generation:
            for client, scene in viewers:
                with client.atomic():
                    scene.rest()

    def recorded(self, event: Event) -> None:
        """The scene's fan-out handler (its own thread): show a just-recorded reach to its
        watchers, at its speed or the session's, from what the event carries; forget a
        session that ended."""
        if event.ended:
            with self._lock:
                self._generation.pop(event.session_id, None)
            return
        if not self.wants(event):
            return
        reach = event.scene
        duration = reach["reach_time_s"] or 1.0
        if reach["speed"]:
            duration = min(duration, 0.8 / reach["speed"])
        self.reach(event.session_id, reach, duration)

    def wants(self, event: Event) -> bool:
        """Whether `recorded` does anything with `event`: a session's end, or a reach of a
        session someone views (asked before the event is handed to the scene's thread)."""
        return event.ended or (event.scene is not None and self.watchers(event.session_id) > 0)

    def kept(self) -> int:
        """Sessions this view keeps something of (viewers or a reach playing)."""
        with self._lock:
            return len(self._scenes.keys() | self._generation.keys())

    def stop(self) -> None:
        self.server.stop()


def iteration_view(row: Iteration) -> dict[str, Any]:
    """What the scene shows of a stored reach."""
    return {
        "index": row.index,
        "theta": row.theta,
        "score": row.score,
        "end_error_cm": row.end_error_cm,
        "trajectory": row.trajectory,
    }


def session_info(db: Session, session_id: int) -> tuple[Arm, str, dict[str, Any] | None] | None:
    """(arm, title, latest reach) of a session for a new viewer; None if there is none."""
    session = db.get(FittingSession, session_id)
    if session is None:
        return None
    patient = storage.get_patient(db, session.patient_id)
    rows = storage.list_iterations(db, session_id)
    latest = iteration_view(rows[-1]) if rows else None
    title = (
        f"{patient.code} · session {session_id} · "
        f"safe θ {session.theta_min:g}–{session.theta_max:g}"
    )
    return arm_of(session.subject), title, latest


def arm_of(subject: dict[str, Any] | None) -> Arm:
    """The arm a session's 3D view draws: its kinematic person, else the default arm."""
    return Arm.from_dict(subject["arm"]) if subject and "arm" in subject else Arm()
