"""A stored session replayed in 3D, reach by reach, as one self-contained HTML page.

Built in a throw-away viser server on a free loopback port (so the live server's viewers
never see it) with viser's scene serializer: the nodes are created once, every stored
reach is played from its trajectory at real speed, and the recording is embedded in viser's
own client page, which needs no server to play.
"""

import numpy as np
import viser

from backend.views.scene import ArmScene, arm_of, frame_camera, iteration_view
from personalizer.kinematic import SHOULDER
from storage import FittingSession, Iteration

REPLAY_FPS = 15
PAUSE_S = 0.4
"""Between two reaches, at rest."""


def replay_html(session: FittingSession, rows: list[Iteration], title: str) -> str:
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        frame_camera(server)
        scene = ArmScene(server.scene, f"/session/{session.id}", arm_of(session.subject), title)
        recording = server.get_scene_serializer()
        for row in rows:
            scene.show(iteration_view(row))
            if row.trajectory:
                _play(scene, recording, row.trajectory)
            recording.insert_sleep(PAUSE_S)
            scene.rest()
        return recording.as_html()
    finally:
        server.stop()


def _play(scene: ArmScene, recording, trajectory: dict) -> None:
    t = np.asarray(trajectory["t"], dtype=float)
    shoulder = np.asarray(trajectory.get("shoulder_position") or [SHOULDER] * len(t))
    frames = np.arange(0.0, t[-1], 1 / REPLAY_FPS)
    for k in np.searchsorted(t, frames).clip(0, len(t) - 1):
        scene.pose(shoulder[k], trajectory["shoulder"][k], trajectory["elbow"][k])
        recording.insert_sleep(1 / REPLAY_FPS)
