"""What watches a session in a load test: a dashboard's event stream and a 3D viewer."""

import json
from dataclasses import dataclass, field
from typing import Any
from urllib.parse import parse_qs, urlsplit

import msgspec
import viser
from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed
from websockets.typing import Subprotocol


@dataclass
class Dashboard:
    """A clinician's live view of one session: the iteration indices it was shown."""

    url: str
    session_id: int
    token: str
    seen: list[int] = field(default_factory=list)
    reconnects: int = 0

    async def watch(self) -> None:
        """Follow the session's event stream until it finishes (reconnecting with ``since``
        when dropped, as the dashboard does)."""
        base = self.url.replace("http://", "ws://")
        while True:
            since = self.seen[-1] if self.seen else 0
            address = f"{base}/api/sessions/{self.session_id}/events?since={since}"
            try:
                bearer = {"Authorization": f"Bearer {self.token}"}
                async with connect(address, additional_headers=bearer, max_size=2**24) as ws:
                    async for text_ in ws:
                        event = json.loads(text_)
                        if event["type"] == "snapshot":
                            self.seen += [i["index"] for i in event["iterations"]]
                        elif event["type"] == "iteration":
                            self.seen.append(event["iteration"]["index"])
                        if event.get("session", {}).get("state") == "finished":
                            return
            except ConnectionClosed:
                pass
            self.reconnects += 1

    def in_order_without_gaps(self, reaches: int) -> bool:
        return self.seen == list(range(1, reaches + 1))


CAMERA = {
    "wxyz": (1.0, 0.0, 0.0, 0.0),
    "position": (0.0, -2.0, 1.0),
    "fov": 0.9,
    "near": 0.01,
    "far": 100.0,
    "image_height": 600,
    "image_width": 800,
    "look_at": (0.0, 0.0, 1.0),
    "up_direction": (0.0, 0.0, 1.0),
}
"""A viewer's camera as the browser reports it (the values do not matter to the server)."""


@dataclass
class Viewer:
    """A 3D view of one session, as the dashboard embeds it: a viser client on the session's
    own scene (``GET /api/sessions/{id}/view``), reading every scene message it is sent."""

    socket: str
    messages: int = 0
    megabytes: float = 0.0

    async def watch(self) -> None:
        """Take the scene's messages until cancelled. Like viser's own client, it first
        reports its camera: viser counts a client as connected from that message on."""
        subprotocol = Subprotocol(f"viser-v{viser.__version__}")
        async with connect(self.socket, subprotocols=[subprotocol], max_size=2**26) as ws:
            await ws.send(msgspec.msgpack.encode({**CAMERA, "type": "ViewerCameraMessage"}))
            async for message in ws:
                self.messages += 1
                self.megabytes += len(message) / 1e6


def view_address(view: dict[str, Any]) -> str:
    """The viser address in a ``GET /api/sessions/{id}/view`` answer."""
    return parse_qs(urlsplit(view["url"]).query)["websocket"][0]
