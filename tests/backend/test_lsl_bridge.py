"""The LSL bridge end to end: `synergyfit serve` and `synergyfit lsl-bridge` as real
processes, this test as the VR application on real LSL streams, all on loopback. The bridge is
killed twice and the server once during a 150-reach session.

liblsl reads its configuration once per process, from $LSLAPICFG: the file below keeps
discovery on this machine (queries to 127.0.0.1 only) and in a session of this test run's own,
so no other LSL program on the machine sees these streams or is seen.
"""

import math
import os
import signal
import subprocess
import time
import uuid
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from backend.clients.lsl_bridge import COMMAND_TYPE, REACH_TYPE, STATES
from backend.local.localserver import synergyfit_command
from personalizer import task

LSL_CONFIG = """\
[ports]
IPv6 = disable

[multicast]
ResolveScope = machine
ListenAddress = 127.0.0.1
MachineAddresses = {{127.0.0.1}}

[lab]
KnownPeers = {{127.0.0.1}}
SessionID = {session}
"""
ITERATIONS = 150


@pytest.fixture(scope="module")
def lsl_config(tmp_path_factory) -> Path:
    """$LSLAPICFG for this process (before its first LSL call) and the bridges it starts."""
    path = tmp_path_factory.mktemp("lsl") / "lsl_api.cfg"
    path.write_text(LSL_CONFIG.format(session=f"synergyfit-test-{uuid.uuid4().hex}"))
    before = os.environ.get("LSLAPICFG")
    os.environ["LSLAPICFG"] = str(path)
    yield path
    if before is None:
        del os.environ["LSLAPICFG"]
    else:
        os.environ["LSLAPICFG"] = before


class Bridges:
    """`synergyfit lsl-bridge` processes for one session, one after the other."""

    def __init__(self, url: str, session_id: int, token: str, stream: str, folder: Path) -> None:
        self.command = [
            *synergyfit_command(),
            "lsl-bridge",
            "--url",
            url,
            "--session",
            str(session_id),
            "--stream",
            stream,
            "--max-wait",
            "120",  # outlasts a server restart
        ]
        self.env = {**os.environ, "SYNERGYFIT_DEVICE_TOKEN": token}
        self.folder = folder
        self.started: list[subprocess.Popen] = []

    def start(self) -> None:
        n = len(self.started)
        with (
            (self.folder / f"bridge-{n}.out").open("wb") as out,
            (self.folder / f"bridge-{n}.err").open("wb") as err,
        ):
            self.started.append(
                subprocess.Popen(self.command, env=self.env, stdout=out, stderr=err)
            )

    def check(self) -> None:
        """Fails the test if the running bridge has died by itself."""
        code = self.started[-1].poll()
        assert code is None, f"bridge exited with {code}:\n" + "\n".join(self.output(-1))

    def kill(self) -> None:
        self.started[-1].send_signal(signal.SIGKILL)
        self.started[-1].wait(timeout=10)

    def output(self, n: int) -> tuple[str, str]:
        n = n % len(self.started)
        return tuple(
            (self.folder / f"bridge-{n}.{kind}").read_text(errors="replace")
            for kind in ("out", "err")
        )

    def stop_all(self) -> None:
        for process in self.started:
            if process.poll() is None:
                process.kill()
                process.wait(timeout=10)


class VrApplication:
    """The VR side as docs/lsl.md tells a developer to write it: apply each command's θ, reach,
    keep the last result until a later iteration is commanded, and send that same result again
    when its iteration is commanded again. Reaches are seeded: end error 0.2–4 cm, time
    0.8–2.5 s; every tenth also carries a score."""

    def __init__(self, name: str, seed: int = 16) -> None:
        import pylsl

        self.pylsl = pylsl
        info = pylsl.StreamInfo(name, REACH_TYPE, 4, pylsl.IRREGULAR_RATE, pylsl.cf_double64, name)
        self.outlet = pylsl.StreamOutlet(info)
        self.rng = np.random.default_rng(seed)
        self.sent: dict[int, tuple[list[float], float]] = {}
        """iteration → (the sample sent, its timestamp)"""
        self.thetas: dict[int, float] = {}
        self.reaches: Counter[int] = Counter()
        self.resends = 0
        self.last = 0

    def connect(self, session_id: int, timeout_s: float = 30) -> None:
        predicate = f"type='{COMMAND_TYPE}' and source_id='synergyfit-command-{session_id}'"
        [info] = self.pylsl.resolve_bypred(predicate, 1, timeout_s)
        self.inlet = self.pylsl.StreamInlet(info, recover=True)

    def push(self, sample: list[float], timestamp: float) -> None:
        self.outlet.push_sample(sample, timestamp)

    def reach(self, iteration: int, theta: float) -> None:
        self.reaches[iteration] += 1
        self.thetas[iteration] = theta
        error_cm, time_s = self.rng.uniform(0.2, 4.0), self.rng.uniform(0.8, 2.5)
        score = float(self.rng.uniform(50, 150)) if iteration % 10 == 0 else math.nan
        sample = [float(iteration), error_cm, time_s, score]
        self.sent[iteration] = (sample, self.pylsl.local_clock())
        self.last = iteration
        self.push(*self.sent[iteration])

    def play(self, on_new_iteration, bridges: "Bridges", deadline_s: float = 240) -> str:
        """Until the session ends (its state); `on_new_iteration(i, θ)` may act first and
        return False to hold the reach back until the iteration is commanded again."""
        deadline = time.monotonic() + deadline_s
        while time.monotonic() < deadline:
            command, _ = self.inlet.pull_sample(timeout=0.5)
            if command is None:
                bridges.check()
                continue
            while (newer := self.inlet.pull_sample(timeout=0.0)[0]) is not None:
                command = newer  # act on the latest: older ones queued while the patient reached
            iteration, theta, state = int(command[0]), command[1], STATES[int(command[2])]
            if state in ("finished", "stopped", "failed"):
                return state
            if state != "running" or iteration < self.last:
                continue
            if iteration == self.last:  # the bridge did not get it: the same result again
                self.resends += 1
                self.push(*self.sent[iteration])
            elif on_new_iteration(iteration, theta):
                self.reach(iteration, theta)
        raise AssertionError(f"session not over after {deadline_s} s, at iteration {self.last}")


def test_a_bridged_session_loses_and_repeats_nothing_across_restarts(
    lsl_config, live_server, tmp_path
):
    clinic = live_server.clinic()
    session_id, token = clinic.connected_session("LSL-001", ITERATIONS, start_theta=1.0)
    stream = f"SynergyFit-Reach-{uuid.uuid4().hex[:8]}"
    vr = VrApplication(stream)
    bridges = Bridges(live_server.url, session_id, token, stream, tmp_path)
    expected_at: dict[int, int] = {}  # bridge number → the iteration it should resume at
    restarted: list[int] = []

    def on_new_iteration(iteration: int, theta: float) -> bool:
        if iteration == 5:  # a malformed sample first: no end error, no score
            vr.push([5.0, math.nan, 1.0, math.nan], vr.pylsl.local_clock())
        if iteration == 20:  # a sample for an iteration the server does not expect
            vr.push([27.0, 1.0, 1.0, math.nan], vr.pylsl.local_clock())
        if iteration == 60 and 1 not in expected_at:
            # The bridge dies; the reach made meanwhile reaches nobody (LSL keeps no history).
            bridges.kill()
            vr.reach(iteration, theta)
            expected_at[1] = 60
            bridges.start()
            return False
        if iteration == 110 and 2 not in expected_at:
            bridges.kill()  # dies while the patient is about to reach
            expected_at[2] = 110
            bridges.start()
            return False
        if iteration == 130 and not restarted:
            live_server.kill()  # the server crashes; the bridge finds out when it sends 130
            live_server.start()
            restarted.append(iteration)
        return True

    try:
        bridges.start()
        expected_at[0] = 1
        vr.connect(session_id)
        final = vr.play(on_new_iteration, bridges)
        assert bridges.started[-1].wait(timeout=30) == 0
    finally:
        bridges.stop_all()
    outputs = [bridges.output(n) for n in range(len(bridges.started))]

    assert final == "finished" and len(outputs) == 3
    for n, (out, err) in enumerate(outputs):
        assert f"Configuration loaded from {lsl_config}" in err  # loopback only, not defaults
        assert "rolling back to defaults" not in err
        assert f"server expects iteration {expected_at[n]} (running)" in out, out
    assert "ignored a malformed reach for iteration 5" in outputs[0][0]
    assert "ignored a reach for iteration 27: expecting 20" in outputs[0][0]
    assert sum(out.count("ignored") for out, _ in outputs) == 2  # repeats pass without a word
    last = f"session finished: {ITERATIONS - 109} reaches forwarded, 1 reconnects, 1 resent"
    assert last in outputs[2][0]  # reach 130, sent to the dead server, then to the new one

    rows = clinic.iterations(session_id)
    assert [r["index"] for r in rows] == list(range(1, ITERATIONS + 1))  # none lost, none twice
    assert vr.reaches == Counter(range(1, ITERATIONS + 1))  # the patient reached once for each
    assert vr.resends >= 1  # reach 60, which no bridge heard the first time
    for row in rows:
        (sent, timestamp), i = vr.sent[row["index"]], row["index"]
        assert row["theta"] == vr.thetas[i]
        assert not row["discarded"]
        if i % 10 == 0:
            assert (row["score"], row["end_error_cm"]) == (sent[3], None)
        else:
            assert (row["end_error_cm"], row["reach_time_s"]) == (sent[1], sent[2])
            assert row["score"] == task.score(sent[1], sent[2])
        clock = row["lsl_clock"]
        assert clock["timestamp_s"] == timestamp
        assert abs(clock["offset_s"]) < 0.01  # one machine, one clock
        in_transit_s = clock["received_s"] - (timestamp + clock["offset_s"])
        assert in_transit_s >= 0
        assert i == 60 or in_transit_s < 10  # 60 waited for the next bridge, then came again
    assert clinic.session(session_id)["state"] == "finished"


def test_without_a_reach_stream_the_bridge_says_so_and_stops(lsl_config, server):
    # the run's shared server: the test only adds a patient and a session of its own
    clinic = server.clinic()
    session_id, token = clinic.connected_session("LSL-002", 5)
    done = subprocess.run(
        [
            *synergyfit_command(),
            "lsl-bridge",
            "--url",
            server.url,
            "--session",
            str(session_id),
            "--stream",
            "nobody-publishes-this",
            "--max-wait",
            "1",
        ],
        env={**os.environ, "SYNERGYFIT_DEVICE_TOKEN": token},
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 1
    assert f"no LSL stream with type='{REACH_TYPE}' and name='nobody-publishes-this'" in done.stderr
    assert clinic.iterations(session_id) == []


def listening_sockets(pid: int) -> set[tuple[str, str, int]]:
    """(protocol, address, port) of every socket process `pid` has bound, from /proc."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = os.readlink(fd)
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    bound = set()
    for protocol in ("udp", "udp6", "tcp", "tcp6"):
        for line in Path(f"/proc/{pid}/net/{protocol}").read_text().splitlines()[1:]:
            fields = line.split()
            if fields[9] not in inodes:
                continue
            address, port = fields[1].split(":")
            if protocol.endswith("6"):
                shown = "::" if set(address) == {"0"} else address
            else:
                shown = ".".join(str(b) for b in reversed(bytes.fromhex(address)))
            bound.add((protocol, shown, int(port, 16)))
    return bound


def bridge_sockets(network: bool) -> set[tuple[str, str, int]]:
    """The sockets of a bridge, with no $LSLAPICFG, while it looks for a stream nobody
    publishes (its command outlet is up by then)."""
    env = {k: v for k, v in os.environ.items() if k != "LSLAPICFG"}
    command = [*synergyfit_command(), "lsl-bridge", "--url", "http://127.0.0.1:9"]
    command += ["--session", "7", "--stream", f"nobody-{uuid.uuid4().hex}", "--max-wait", "30"]
    bridge = subprocess.Popen(
        [*command, *(["--network"] if network else [])],
        env={**env, "SYNERGYFIT_DEVICE_TOKEN": "t" * 32},
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        deadline = time.monotonic() + 60
        while not any(port == MULTICAST_PORT for _, _, port in listening_sockets(bridge.pid)):
            assert bridge.poll() is None and time.monotonic() < deadline, "no outlet came up"
            time.sleep(0.2)
        time.sleep(0.5)
        return listening_sockets(bridge.pid)
    finally:
        bridge.kill()
        bridge.wait(timeout=10)


MULTICAST_PORT = 16571
"""liblsl's discovery port, where an outlet answers searches."""


def test_a_bridge_keeps_lsl_discovery_to_this_machine_unless_told_network():
    own = bridge_sockets(network=False)
    discovery = {(protocol, address) for protocol, address, port in own if port == MULTICAST_PORT}
    assert discovery == {("udp", "127.0.0.1")}, own
    assert not [s for s in own if s[0].endswith("6")], own  # nothing on IPv6
    shared = bridge_sockets(network=True)
    assert ("udp", "0.0.0.0", MULTICAST_PORT) in shared, shared
