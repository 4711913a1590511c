"""`synergyfit device`: the reference device, a simulated patient playing a connected session.

It does what a VR application does (docs/device-protocol.md), over the WebSocket: receive the
iteration and θ to apply, reach at θ, send the score, receive the next iteration and θ, until
the session is no longer running. The patient is a seeded grey-box person
(`personalizer.GreyBoxPatient`), so two runs with the same seed make the same reaches.

Exactly once, the device's half: a sent reach is kept (its message, and the patient's state
before it) until the server acknowledges it by expecting the next iteration. After a lost
connection the device reconnects (backoff; it gives up after `max_wait_s` without hearing
from the server) and the server's first message names the iteration it expects: the next one
if the reach was committed, else the same one, and then the device sends the very same
message again. The patient never reaches twice for one iteration, so the θ sequence is the
one of an uninterrupted run.

With `--serial`, the device is also the patient's prosthesis: once the session has ended it
waits (`--configure-wait` seconds) for the clinician to send the accepted θ, holds it if it is
meant for its serial, and acknowledges it (`configure`, docs/device-protocol.md §6).
"""

import argparse
import asyncio
import json
import os
import random
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import urlsplit, urlunsplit

import httpx
from websockets.asyncio.client import ClientConnection, connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidStatus, InvalidURI

from backend.schemas import SCORE_MAX
from personalizer import SUBJECTS, GreyBoxPatient

ENDED = ("finished", "stopped", "failed")
WAITING = ("created", "paused")


class DeviceError(RuntimeError):
    """The server refused the device for good, or could not be reached for too long."""


@dataclass
class Reach:
    iteration: int
    theta: float
    body: dict[str, Any]
    """The reach message, as JSON."""
    message: str = field(init=False)
    """Exactly what was sent, so a resend is byte for byte the same."""
    sent_at: float = 0.0
    round_trip_s: float | None = None

    def __post_init__(self) -> None:
        self.message = json.dumps(self.body)


@dataclass(kw_only=True)
class DeviceLink:
    """The device's half of the protocol over the task WebSocket, whatever makes the reaches.

    A subclass says how a new reach is made (`new_reach`); it may undo one that the server
    wants again at another θ (`redo`) and hear every answer (`heard`). The rest, exactly once
    and reconnecting, is here: `synergyfit device` and `synergyfit lsl-bridge` share it.
    """

    on_reach: Callable[[Reach], None] = lambda reach: None
    """Called once per acknowledged reach (with its round trip)."""
    say: Callable[[str], None] = lambda text: None
    """Told about reconnects, resends and pauses."""
    acknowledged: list[Reach] = field(default_factory=list)
    pending: Reach | None = None
    connections: int = 0
    resends: int = 0
    heard_at: float = 0.0
    """Event-loop time the server was last heard from, or a reach was ready for it: a lost
    connection counts towards `max_wait_s` from there."""

    async def new_reach(self, iteration: int, theta: float) -> dict[str, Any]:
        """The message of a new reach for `iteration` at `theta`."""
        raise NotImplementedError

    def redo(self, reach: Reach) -> None:
        """The server wants `reach`'s iteration again at another θ: it is about to be made anew."""

    def heard(self, answer: dict[str, Any]) -> None:
        """Each message from the server: `next`, or an error naming the session's state."""

    async def reach(self, iteration: int, theta: float) -> Reach:
        """The reach for `iteration` at `theta`: the one already sent if the server lacks it."""
        pending = self.pending
        if pending is not None and iteration < pending.iteration:
            raise DeviceError(f"server expects iteration {iteration}, but acknowledged it before")
        if pending is not None and iteration == pending.iteration:
            if theta == pending.theta:
                self.resends += 1
                self.say(f"resending reach {iteration}: the server did not record it")
                return pending
            self.redo(pending)
        self.pending = Reach(iteration, theta, await self.new_reach(iteration, theta))
        return self.pending

    def acknowledge(self, iteration: int, now: float) -> None:
        """The server expects `iteration`: the reach sent before it is committed."""
        if self.pending is not None and iteration > self.pending.iteration:
            self.pending.round_trip_s = now - self.pending.sent_at
            self.acknowledged.append(self.pending)
            self.on_reach(self.pending)
            self.pending = None

    async def exchange(self, ws: ClientConnection) -> str:
        """Reach until the session leaves `running` (its state) or the connection is lost."""
        loop = asyncio.get_running_loop()
        while True:
            answer = json.loads(await ws.recv())
            self.heard_at = loop.time()
            if answer["type"] == "error":
                if answer.get("state") in ENDED + WAITING:
                    self.heard(answer)
                    return answer["state"]
                if answer["status"] == 503:  # storage busy: the server closes, we reconnect
                    continue
                raise DeviceError(f"server refused: {answer['status']} {answer['detail']}")
            self.acknowledge(answer["iteration"], self.heard_at)
            self.heard(answer)
            if answer["state"] != "running":
                return answer["state"]
            reach = await self.reach(answer["iteration"], answer["theta"])
            self.heard_at = reach.sent_at = loop.time()
            await ws.send(reach.message)

    async def play(
        self, url: str, token: str, max_wait_s: float = 60.0, poll_s: float = 1.0
    ) -> str:
        """Play the session at `url` (the task WebSocket) with its device `token` (sent in
        the ``Authorization`` header, never in the URL) to its end; its final state."""
        headers = {"Authorization": f"Bearer {token}"}
        loop = asyncio.get_running_loop()
        self.heard_at = loop.time()
        delay = 0.1
        while True:
            try:
                async with connect(
                    url,
                    additional_headers=headers,
                    open_timeout=10,
                    max_size=2**20,
                    compression=None,
                ) as ws:
                    self.connections += 1
                    delay = 0.1
                    state = await self.exchange(ws)
                if state in ENDED:
                    return state
                self.say(f"session is {state}: asking again in {poll_s:.0f} s")
                await asyncio.sleep(poll_s)
                self.heard_at = loop.time()
            except (OSError, TimeoutError, ConnectionClosed, InvalidHandshake) as error:
                if isinstance(error, InvalidStatus) and error.response.status_code < 500:
                    raise DeviceError(f"server refused the connection: {error}") from None
                if loop.time() - self.heard_at > max_wait_s:
                    raise DeviceError(f"no server for {max_wait_s:.0f} s ({error})") from None
                self.say(f"no connection ({type(error).__name__}): retrying in {delay:.1f} s")
                await asyncio.sleep(delay)
                delay = min(2 * delay, 2.0)


@dataclass
class ReferenceDevice(DeviceLink):
    """A seeded simulated patient playing the device (`synergyfit device`)."""

    patient: GreyBoxPatient
    pace_s: float = 0.0
    """Seconds between receiving θ and reaching (a real reach takes 1–2 s)."""
    before: dict[str, Any] | None = None
    """The patient's state before the pending reach: redo it from there if θ changes."""

    async def new_reach(self, iteration: int, theta: float) -> dict[str, Any]:
        if self.pace_s:
            await asyncio.sleep(self.pace_s)
        self.before = self.patient.state
        score = min(max(float(self.patient.reach(theta)), 0.0), SCORE_MAX)
        return {"iteration": iteration, "score": score}

    def redo(self, reach: Reach) -> None:
        self.patient = GreyBoxPatient.from_state(self.before)


def task_url(base: str, session_id: int) -> str:
    """ws(s)://…/api/sessions/{id}/task from the server's http(s) URL."""
    parts = urlsplit(base)
    scheme = {"http": "ws", "https": "wss"}.get(parts.scheme, parts.scheme)
    path = f"{parts.path.rstrip('/')}/api/sessions/{session_id}/task"
    return urlunsplit((scheme, parts.netloc, path, "", ""))


def hold_configuration(
    base: str, session_id: int, token: str, serial: str, wait_s: float
) -> dict[str, Any] | None:
    """Wait up to `wait_s` for a `configure` meant for this prosthesis (`serial`), hold its θ
    and acknowledge it; the message, or None when none came. One meant for another serial is
    never applied (nor acknowledged)."""
    headers = {"Authorization": f"Bearer {token}"}
    path = f"{base.rstrip('/')}/api/sessions/{session_id}"
    deadline = time.monotonic() + wait_s
    with httpx.Client(headers=headers, timeout=10) as client:
        while True:
            answer = client.get(f"{path}/configure")
            answer.raise_for_status()
            if answer.status_code == 200 and answer.json()["serial"] == serial:
                message = answer.json()
                body = {"configuration": message["configuration"], "serial": serial}
                client.post(f"{path}/configured", json=body).raise_for_status()
                return message
            if time.monotonic() > deadline:
                return None
            time.sleep(0.5)


def device(args: argparse.Namespace) -> int:
    seed = args.seed if args.seed is not None else random.SystemRandom().randrange(2**31)
    print(f"subject {args.subject}, seed {seed}, session {args.session} at {args.url}")

    def show(reach: Reach) -> None:
        score = reach.body["score"]
        print(f"{reach.iteration:4d}  θ = {reach.theta:.4f}  J = {score:7.2f}", flush=True)

    def say(text: str) -> None:
        print(f"      {text}", flush=True)

    patient = GreyBoxPatient(SUBJECTS[args.subject], seed)
    player = ReferenceDevice(patient, pace_s=args.pace, on_reach=show, say=say)
    try:
        state = asyncio.run(
            player.play(task_url(args.url, args.session), args.token, args.max_wait)
        )
    except (DeviceError, InvalidURI) as error:
        print(f"device stopped: {error}", file=sys.stderr)
        return 1
    last = player.acknowledged[-1] if player.acknowledged else None
    print(
        f"session {state}: {len(player.acknowledged)} reaches acknowledged, "
        f"{max(player.connections - 1, 0)} reconnects, {player.resends} resent"
        + (f"; last θ {last.theta:.4f}, J {last.body['score']:.2f}" if last else "")
    )
    if args.serial:
        return configure(args)
    return 0


def configure(args: argparse.Namespace) -> int:
    print(f"prosthesis {args.serial}: waiting {args.configure_wait:g} s for a θ", flush=True)
    try:
        message = hold_configuration(
            args.url, args.session, args.token, args.serial, args.configure_wait
        )
    except httpx.HTTPError as error:
        print(f"device stopped: {error}", file=sys.stderr)
        return 1
    if message is None:
        print(f"prosthesis {args.serial}: no θ was sent")
        return 0
    print(
        f"prosthesis {args.serial}: holds θ = {message['theta']:.4f} (session "
        f"{message['session']}, decision {message['decision']}), acknowledged",
        flush=True,
    )
    return 0


def add_connection_arguments(parser: argparse.ArgumentParser) -> None:
    """Where the device connects, and how long it keeps trying (any `DeviceLink` command)."""
    token = os.environ.get("SYNERGYFIT_DEVICE_TOKEN")
    parser.add_argument("--url", required=True, help="the server, e.g. http://127.0.0.1:8000")
    parser.add_argument("--session", type=int, required=True, help="the connected session's id")
    parser.add_argument(
        "--token",
        default=token,
        required=not token,
        help="its device token (default $SYNERGYFIT_DEVICE_TOKEN, which keeps it out of `ps`;"
        " write --token=T, as a token may begin with '-')",
    )
    parser.add_argument(
        "--max-wait", type=float, default=60.0, help="give up after this long without a server"
    )


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_connection_arguments(parser)
    parser.add_argument("--subject", choices=sorted(SUBJECTS), default="A")
    parser.add_argument("--seed", type=int, help="the patient's noise seed (default: drawn)")
    parser.add_argument("--pace", type=float, default=0.0, help="seconds per reach (default 0)")
    parser.add_argument(
        "--serial", help="be the prosthesis with this serial: hold the θ sent after the session"
    )
    parser.add_argument(
        "--configure-wait",
        type=float,
        default=60.0,
        help="with --serial: how long to wait for the θ after the session (default 60 s)",
    )
    parser.set_defaults(handler=device)
