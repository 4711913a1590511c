"""Crash: SIGKILL the server in the middle of a connected session and start it again; the
device reconnects and finishes, and the session is the one an uninterrupted run makes."""

import re
import subprocess

from tests.helpers import device_command, device_env, poll_until, reach_lines

ITERATIONS = 150
KILL_AFTER = 40
SEED = "11"
PACE_S = "0.02"
"""A little time per reach, so that polling sees the session in the middle."""


def start_device(server, session_id: int, token: str, *options: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        device_command(server, session_id, "--seed", SEED, "--max-wait", "120", *options),
        env=device_env(token),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def finish(device: subprocess.Popen[str]) -> str:
    out, err = device.communicate(timeout=180)
    assert device.returncode == 0, out[-2000:] + err
    return out


def test_a_killed_server_loses_and_repeats_nothing(live_server):
    clinic = live_server.clinic()
    crashed, token = clinic.connected_session(
        "CRASH-001", ITERATIONS, start_theta=1.0, stop_when_confident=False
    )
    devices = [start_device(live_server, crashed, token, "--pace", PACE_S)]
    try:
        reached = poll_until(
            lambda: (n := clinic.session(crashed)["iteration"] - 1) >= KILL_AFTER and n,
            timeout_s=120,
            what=f"{KILL_AFTER} iterations",
            every_s=0.02,
        )
        live_server.kill()
        assert devices[0].poll() is None, "the device must outlive the server"
        live_server.start()
        # Meanwhile, the same patient (seed) and personalizer in a session never interrupted.
        clinic = live_server.clinic()  # the first client's connection died with the server
        reference, token = clinic.connected_session(
            "CRASH-002", ITERATIONS, start_theta=1.0, stop_when_confident=False
        )
        devices.append(start_device(live_server, reference, token))
        out = finish(devices[0])
        finish(devices[1])
    finally:
        for device in devices:
            if device.poll() is None:
                device.kill()
                device.wait()

    assert reached < ITERATIONS
    assert int(re.search(r"(\d+) reconnects", out)[1]) >= 1, out[-2000:]
    rows = clinic.iterations(crashed)
    assert [r["index"] for r in rows] == list(range(1, ITERATIONS + 1))  # no gap, no duplicate
    assert [p[0] for p in reach_lines(out)] == list(range(1, ITERATIONS + 1))
    assert clinic.session(crashed)["state"] == "finished"
    expected = clinic.iterations(reference)
    assert [r["theta"] for r in rows] == [r["theta"] for r in expected]
    assert [r["score"] for r in rows] == [r["score"] for r in expected]
    assert clinic.session(crashed)["result"] == clinic.session(reference)["result"]
