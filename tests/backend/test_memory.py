"""Bounded memory: whatever the server keeps per session is gone once the session ends.

A small soak in-process: sessions created, played to their end over the task WebSocket and
finished one after another, every other one watched by a dashboard meanwhile; then nothing
of them is left in the live path's structures, and the memory our code holds does not grow
with the sessions seen (`synergyfit loadtest --soak` runs the same on a real server, longer,
and reads its resident memory).
"""

import gc
import time
import tracemalloc
from pathlib import Path

from tests.helpers import connected_session

REACHES = 3
ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("backend", "storage", "personalizer")
"""Whose allocations are weighed: the libraries' own bounded caches fill up over the first
hundred requests or so, whatever the sessions."""


def one_life(client, auth, k: int) -> None:
    patient = client.post("/api/patients", json={"code": f"SOAK-{k:03d}"}, headers=auth).json()
    session_id, device = connected_session(client, auth, patient, iterations=REACHES)
    watching = k % 2 == 0
    if watching:
        dashboard = client.websocket_connect(f"/api/sessions/{session_id}/events", headers=auth)
        events = dashboard.__enter__()
        assert events.receive_json()["type"] == "snapshot"
    with client.websocket_connect(f"/api/sessions/{session_id}/task", headers=device) as ws:
        answer = ws.receive_json()
        while answer["state"] == "running":
            ws.send_json({"iteration": answer["iteration"], "score": 100.0 + k % 7})
            answer = ws.receive_json()
    assert answer["state"] == "finished"
    if watching:
        while events.receive_json()["session"]["state"] != "finished":
            pass
        dashboard.__exit__(None, None, None)


def kept(app) -> dict[str, int]:
    """What the app keeps per session, once the last events have been published and every
    socket's closing has run (both come a moment after the client has its answer)."""
    live = app.state.live
    deadline = time.monotonic() + 30
    while True:
        counts = {
            "session turns": len(live.gate),
            "warm states": len(live.warm),
            "devices": len(live.presence),
            "dashboards": len(app.state.dashboards),
            "3D scenes": app.state.scene.kept(),
        }
        if not any(counts.values()) or time.monotonic() > deadline:
            return counts
        time.sleep(0.01)


def test_nothing_of_an_ended_session_is_kept(client, auth):
    for k in range(4):
        one_life(client, auth, k)
    assert not any(kept(client.app).values()), kept(client.app)


def test_memory_after_a_small_soak_does_not_grow_with_the_sessions(client, auth):
    for k in range(15):  # caches, pools and lazily built statements warm up
        one_life(client, auth, k)
    # both snapshots traced, each once the last session's closing has run, after 15 and after
    # 45 sessions: what a finished session leaves for a moment (an idle thread's last read,
    # its state) is in both and cancels; only what grows with the sessions remains
    tracemalloc.start()
    try:
        snapshots = []
        for first, last in ((15, 30), (30, 60)):
            for k in range(first, last):
                one_life(client, auth, k)
            assert not any(kept(client.app).values()), kept(client.app)
            gc.collect()
            snapshots.append(tracemalloc.take_snapshot())
    finally:
        tracemalloc.stop()
    before, after = snapshots
    ours = [tracemalloc.Filter(True, f"{ROOT / package}/*") for package in PACKAGES]
    growth = after.filter_traces(ours).compare_to(before.filter_traces(ours), "lineno")
    grown = sum(stat.size_diff for stat in growth)
    assert grown < 30 * 512, f"{grown / 30:.0f} bytes more per session: {growth[:3]}"
