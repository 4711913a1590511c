"""`synergyfit lsl-bridge`: a session's connected task over Lab Streaming Layer (docs/lsl.md).

A VR application (or any LSL program) publishes each reach's result on a stream of type
``SynergyFitReach``; the bridge forwards it to the server over the task WebSocket, with the
device protocol's exactly-once rules and reconnects (`backend.clients.device.DeviceLink`, the code
`synergyfit device` runs), and publishes each answer, the iteration to reach, its θ and the
session's state, on its own stream ``SynergyFit-Command-<session>`` (``SynergyFitCommand``).

Exactly once across LSL, where a sample pushed while nobody listens is gone: the bridge
publishes the current command again every `repeat_s` while it waits for a reach, and the
application keeps its last result until a command for a later iteration arrives. A command
for the iteration it has already answered means "not received: send the same result again".
The bridge forwards one result per iteration, the first for the iteration the server expects,
and ignores the others: silently a repeat of the reach it just had acknowledged (the
application saw the command repeated while its patient reached), saying so for anything else
(stale or future iterations, malformed samples).

On this machine only, by default: liblsl finds streams and answers searches across the local
network, and its discovery sockets listen on every address. A bridge runs next to its
application, so unless it is told `--network` (or given an LSL configuration of the
operator's own in ``$LSLAPICFG``), it sets liblsl's resolve scope to this machine and its
discovery listener to the loopback address (`THIS_MACHINE`): a stream published elsewhere on
the network is never taken for the application's, and nobody else on the network finds the
bridge's commands by searching. liblsl (1.18) has no setting for the address of an outlet's
data port: it listens on every address; docs/lsl.md says what to keep behind a firewall.

Clocks: each forwarded reach carries its LSL timestamp (the sender's clock), the bridge's
`time_correction()` for the sender and the bridge's `local_clock()` at arrival; the server
stores them with the reach (``lsl_clock``), so reaches line up with other LSL recordings.
"""

import argparse
import asyncio
import math
import os
import sys
from dataclasses import dataclass
from typing import Any

import pylsl
from pydantic import ValidationError
from websockets.exceptions import InvalidURI

from backend.clients.device import (
    DeviceError,
    DeviceLink,
    Reach,
    add_connection_arguments,
    task_url,
)
from backend.schemas import ReachIn

REACH_TYPE = "SynergyFitReach"
REACH_CHANNELS = ("iteration", "end_error_cm", "reach_time_s", "score")
"""The application's channels (float64); the fourth is optional, NaN when absent."""
COMMAND_TYPE = "SynergyFitCommand"
COMMAND_NAME = "SynergyFit-Command-{session}"
COMMAND_CHANNELS = (("iteration", "count"), ("theta", "ratio"), ("state", "code"))
STATES = ("created", "running", "paused", "finished", "stopped", "failed")
"""The command's state channel is the index of the session's state in this tuple."""


THIS_MACHINE = """\
[ports]
IPv6 = disable

[multicast]
ResolveScope = machine
ListenAddress = 127.0.0.1
"""
"""liblsl's configuration for a bridge and its application on one machine."""


def keep_lsl_to_this_machine(network: bool) -> None:
    """Before any other LSL call: this machine's scope, unless `network` or the operator's
    own configuration (``$LSLAPICFG``) says otherwise."""
    if not network and not os.environ.get("LSLAPICFG"):
        pylsl.set_config_content(THIS_MACHINE)


def command_outlet(session_id: int) -> pylsl.StreamOutlet:
    """The bridge's stream; its source id is the session's, so a reader's inlet follows a
    restarted bridge by itself."""
    info = pylsl.StreamInfo(
        COMMAND_NAME.format(session=session_id),
        COMMAND_TYPE,
        len(COMMAND_CHANNELS),
        pylsl.IRREGULAR_RATE,
        pylsl.cf_double64,
        f"synergyfit-command-{session_id}",
    )
    channels = info.desc().append_child("channels")
    for label, unit in COMMAND_CHANNELS:
        channel = channels.append_child("channel")
        channel.append_child_value("label", label)
        channel.append_child_value("unit", unit)
    info.desc().append_child_value("states", " ".join(STATES))
    return pylsl.StreamOutlet(info)


def reach_inlet(name: str | None, timeout_s: float) -> pylsl.StreamInlet:
    """The inlet of the first reach stream found (of that name, if given), opened."""
    predicate = f"type='{REACH_TYPE}'" + (f" and name='{name}'" if name else "")
    found = pylsl.resolve_bypred(predicate, 1, timeout_s)
    if not found:
        raise DeviceError(f"no LSL stream with {predicate} within {timeout_s:.0f} s")
    info = found[0]
    if info.channel_count() not in (3, 4) or info.channel_format() != pylsl.cf_double64:
        raise DeviceError(
            f"LSL stream {info.name()!r} has {info.channel_count()} channels of format"
            f" {info.channel_format()}: expected 3 or 4 float64 ({', '.join(REACH_CHANNELS)})"
        )
    inlet = pylsl.StreamInlet(info, recover=True)
    inlet.open_stream(timeout_s)
    return inlet


def reach_message(sample: list[float], clock: dict[str, float]) -> dict[str, Any]:
    """The device-protocol message of one reach sample (with its score, if it has one, else
    its end error and time); `ValueError` if it is not a valid reach."""
    iteration, end_error_cm, reach_time_s, *rest = sample
    body: dict[str, Any] = {"iteration": int(iteration)}
    if rest and math.isfinite(rest[0]):
        body["score"] = rest[0]
    else:
        body |= {"end_error_cm": end_error_cm, "reach_time_s": reach_time_s}
    body["lsl_clock"] = clock
    try:
        ReachIn.model_validate(body)
    except ValidationError as error:
        problems = (
            f"{'.'.join(map(str, e['loc'])) or 'reach'}: {e['msg']}" for e in error.errors()
        )
        raise ValueError("; ".join(problems)) from None
    return body


@dataclass
class LslBridge(DeviceLink):
    inlet: pylsl.StreamInlet
    outlet: pylsl.StreamOutlet
    repeat_s: float = 0.5
    """While waiting for a reach, the command is published again this often."""
    command: list[float] | None = None
    """The last command published: iteration, θ, state."""

    def heard(self, answer: dict[str, Any]) -> None:
        state = float(STATES.index(answer["state"]))
        if answer["type"] == "next":
            if self.command is None:
                self.say(f"server expects iteration {answer['iteration']} ({answer['state']})")
            self.command = [float(answer["iteration"]), answer["theta"], state]
        elif self.command is not None:
            self.command = [*self.command[:2], state]
        self.publish()

    def publish(self) -> None:
        if self.command is not None:
            self.outlet.push_sample(self.command)

    async def new_reach(self, iteration: int, theta: float) -> dict[str, Any]:
        while True:
            sample, timestamp = await asyncio.to_thread(self.inlet.pull_sample, self.repeat_s)
            if sample is None:
                self.publish()
                continue
            received = pylsl.local_clock()
            if sample[0] == iteration - 1:  # a repeat of the reach just acknowledged: harmless
                continue
            if sample[0] != iteration:
                self.say(f"ignored a reach for iteration {sample[0]:g}: expecting {iteration}")
                continue
            offset = await asyncio.to_thread(self.inlet.time_correction, 5.0)
            clock = {"timestamp_s": timestamp, "offset_s": offset, "received_s": received}
            try:
                return reach_message(sample, clock)
            except ValueError as error:
                self.say(f"ignored a malformed reach for iteration {iteration}: {error}")


def show(reach: Reach) -> None:
    body, clock = reach.body, reach.body["lsl_clock"]
    measured = (
        f"J = {body['score']:7.2f}"
        if "score" in body
        else f"e = {body['end_error_cm']:.2f} cm  t = {body['reach_time_s']:.3f} s"
    )
    print(
        f"{reach.iteration:4d}  θ = {reach.theta:.4f}  {measured}"
        f"  offset {1000 * clock['offset_s']:+.3f} ms",
        flush=True,
    )


def lsl_bridge(args: argparse.Namespace) -> int:
    def say(text: str) -> None:
        print(f"      {text}", flush=True)

    keep_lsl_to_this_machine(args.network)
    try:
        outlet = command_outlet(args.session)
        inlet = reach_inlet(args.stream, args.max_wait)
        source, target = inlet.info(), COMMAND_NAME.format(session=args.session)
        say(f"reaches from {source.name()!r} ({source.hostname()}), commands on {target!r}")
        bridge = LslBridge(inlet=inlet, outlet=outlet, on_reach=show, say=say)
        state = asyncio.run(
            bridge.play(task_url(args.url, args.session), args.token, args.max_wait)
        )
    except (DeviceError, InvalidURI, TimeoutError) as error:
        print(f"lsl-bridge stopped: {error}", file=sys.stderr)
        return 1
    print(
        f"session {state}: {len(bridge.acknowledged)} reaches forwarded, "
        f"{max(bridge.connections - 1, 0)} reconnects, {bridge.resends} resent"
    )
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_connection_arguments(parser)  # --max-wait also bounds the search for the reach stream
    parser.add_argument(
        "--stream", metavar="NAME", help=f"the {REACH_TYPE} stream's name (default: the first)"
    )
    parser.add_argument(
        "--network",
        action="store_true",
        help="find the application's stream, and be found, across the local network (default:"
        " this machine only; $LSLAPICFG, when set, decides instead)",
    )
    parser.set_defaults(handler=lsl_bridge)
