"""The API's documentation pages (Swagger UI at /docs, ReDoc at /redoc) that load with no
internet: their scripts and styles are the copies the `fastapi-offline` package ships
(MIT, like Swagger UI and ReDoc themselves), served from this server. The pages carry no
inline script (Swagger UI starts from ``frontend_static/docs/swagger-init.js``), and their
Content-Security-Policy keeps every load on this server. ReDoc's script is served with the one
address it would load from the internet (its maker's logo, from a CDN, in the sidebar) left
blank: the logo's own error handler then leaves it out, so the page sends no request off the
machine and logs no error.
"""

from functools import cache
from pathlib import Path

import fastapi_offline
from fastapi import APIRouter, FastAPI
from fastapi.responses import HTMLResponse, Response
from fastapi.staticfiles import StaticFiles

ASSETS = Path(fastapi_offline.__file__).parent / "static"
ASSETS_URL = "/docs-assets"

REDOC_LOGO = "https://cdn.redoc.ly/redoc/logo-mini.svg"
REDOC_SCRIPT = "/docs/redoc.standalone.js"

router = APIRouter(include_in_schema=False)


ONLY_THIS_SERVER = (
    "default-src 'self'; img-src 'self' data:; style-src 'self' 'unsafe-inline'; "
    "worker-src 'self' blob:; object-src 'none'; base-uri 'self'; frame-ancestors 'self'"
)
"""The documentation scripts set styles inline and ReDoc may run its search in a blob
worker; nothing is loaded from anywhere else."""


def _page(title: str, head: str, body: str) -> HTMLResponse:
    return HTMLResponse(
        "<!doctype html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>{title}</title>"
        f'<link rel="icon" href="{ASSETS_URL}/favicon.png">{head}</head>'
        f"<body>{body}</body></html>",
        headers={"Content-Security-Policy": ONLY_THIS_SERVER},
    )


@router.get("/docs")
def swagger_ui() -> HTMLResponse:
    return _page(
        "SynergyFit API",
        f'<link rel="stylesheet" href="{ASSETS_URL}/swagger-ui.css">',
        '<div id="swagger-ui"></div>'
        f'<script src="{ASSETS_URL}/swagger-ui-bundle.js"></script>'
        '<script src="/docs/swagger-init.js"></script>',
    )


@router.get("/redoc")
def redoc() -> HTMLResponse:
    return _page(
        "SynergyFit API (ReDoc)",
        "",
        f'<redoc spec-url="/openapi.json"></redoc><script src="{REDOC_SCRIPT}"></script>',
    )


@cache
def _offline_redoc() -> bytes:
    script = (ASSETS / "redoc.standalone.js").read_text(encoding="utf-8")
    if REDOC_LOGO not in script:
        raise RuntimeError(f"ReDoc's script no longer names {REDOC_LOGO}: check what it loads")
    return script.replace(REDOC_LOGO, "").encode()


@router.get(REDOC_SCRIPT)
def redoc_script() -> Response:
    """ReDoc's script without its one remote address (the sidebar's logo)."""
    return Response(
        _offline_redoc(),
        media_type="text/javascript",
        headers={"Cache-Control": "public, max-age=3600"},
    )


def install(app: FastAPI) -> None:
    """Call on an app made with ``docs_url=None, redoc_url=None``."""
    app.include_router(router)
    app.mount(ASSETS_URL, StaticFiles(directory=ASSETS), name="docs-assets")
