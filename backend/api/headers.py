"""Security headers on every HTTP response, and ``Cache-Control: no-store`` on the API's.

The Content-Security-Policy allows scripts, styles and connections from this origin only
(the dashboard has no inline script or style, and its WebSockets are same-origin), images
from here and ``data:`` (charts), and frames only from the 3D view's port (viser's own
server). No page of ours may be framed (``frame-ancestors 'none'``, and the older
``X-Frame-Options`` for browsers without CSP 2).
"""

from starlette.datastructures import MutableHeaders
from starlette.types import ASGIApp, Message, Receive, Scope, Send

REPLAY_POLICY = "sandbox allow-scripts; frame-ancestors 'none'"
"""The replay is viser's self-contained page, whose scripts are inline and decompress more
inline code: it cannot run under `policy`. It is a document to save and open, not a page of
the dashboard; rendered here, the sandbox gives it an origin of its own, so its scripts reach
neither the clinician's token nor the API."""


def policy(viser_port: int) -> str:
    return "; ".join(
        (
            "default-src 'self'",
            "script-src 'self'",
            "style-src 'self'",
            "img-src 'self' data:",
            "connect-src 'self'",
            f"frame-src http://*:{viser_port} https://*:{viser_port}",
            "object-src 'none'",
            "base-uri 'none'",
            "form-action 'self'",
            "frame-ancestors 'none'",
        )
    )


class SecurityHeaders:
    """Pure ASGI (no response buffering): the reach path pays a few header lines only."""

    def __init__(self, app: ASGIApp, viser_port: int) -> None:
        self.app = app
        self.headers = {
            "Content-Security-Policy": policy(viser_port),
            "X-Content-Type-Options": "nosniff",
            "X-Frame-Options": "DENY",
            "Referrer-Policy": "no-referrer",
        }

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        patient_data = scope["path"].startswith("/api/")

        async def send_with_headers(message: Message) -> None:
            if message["type"] == "http.response.start":
                headers = MutableHeaders(scope=message)
                for name, value in self.headers.items():
                    headers.setdefault(name, value)
                if patient_data:
                    headers["Cache-Control"] = "no-store"
            await send(message)

        await self.app(scope, receive, send_with_headers)
