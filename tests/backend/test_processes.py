"""Two `synergyfit serve` processes over one PostgreSQL database: a dashboard on
one sees every event of a device on the other, in order; a simulated session whose process
is killed with SIGKILL goes on, on the other, within 5 s, and loses no reach."""

import asyncio
import time

from sqlalchemy import text

import storage
from backend.clients.loadtest import Dashboard, run_devices

REACHES = 25
TAKEOVER_S = 5.0


def stored(url: str, session_id: int) -> tuple[list[int], str | None]:
    """The session's stored iteration indices, and the process driving it."""
    engine = storage.make_engine(url)
    with engine.connect() as connection:
        indices = connection.execute(
            text('SELECT "index" FROM iterations WHERE session_id = :s ORDER BY "index"'),
            {"s": session_id},
        ).scalars()
        indices = list(indices)
        driver = connection.execute(
            text("SELECT driver FROM fitting_sessions WHERE id = :s"), {"s": session_id}
        ).scalar()
    engine.dispose()
    return indices, driver


def test_events_cross_processes_and_a_killed_driver_is_taken_over(two_servers):
    first, second = two_servers
    clinic = first.clinic()
    session_id, device_token = clinic.connected_session("TWO-1", REACHES)
    token = clinic.http.headers["Authorization"].split()[1]

    # A device on the first process, a dashboard on the second.
    dashboard = Dashboard(second.url, session_id, token)
    devices, _ = asyncio.run(
        run_devices([first.url], [(session_id, device_token)], 0.0, 120, [dashboard], [])
    )
    assert [r.iteration for r in devices[0].acknowledged] == list(range(1, REACHES + 1))
    assert dashboard.seen == list(range(1, REACHES + 1))  # every event, in order, no gap

    # A simulated session, driven by one of them; kill that one.
    patient = clinic.call("POST", "/api/patients", json={"code": "TWO-2"})
    body = {"task": "simulated", "subject": "B", "seed": 4, "speed": 20, "iterations": 400}
    simulated = clinic.call("POST", f"/api/patients/{patient['id']}/sessions", json=body)
    clinic.call("POST", f"/api/sessions/{simulated['id']}/start")
    clinic.close()
    deadline = time.monotonic() + 30
    while len((seen := stored(first.database_url, simulated["id"]))[0]) < 10:
        assert time.monotonic() < deadline, "the simulated session did not start"
        time.sleep(0.1)
    driver = seen[1]
    victim, survivor = (first, second) if f":{first.process.pid}:" in driver else (second, first)
    assert f":{victim.process.pid}:" in driver
    victim.kill()
    killed_at = time.monotonic()
    before, _ = stored(first.database_url, simulated["id"])
    while len((after := stored(first.database_url, simulated["id"]))[0]) <= len(before):
        assert time.monotonic() - killed_at < 2 * TAKEOVER_S, "nobody took the session over"
        time.sleep(0.05)
    taken_over_s = time.monotonic() - killed_at
    indices, new_driver = after
    assert f":{survivor.process.pid}:" in new_driver
    assert taken_over_s < TAKEOVER_S
    assert indices == list(range(1, len(indices) + 1))  # nothing lost, nothing twice
