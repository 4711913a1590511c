"""The FastAPI application: its lifespan owns the engine, the session runner, the sign-in
limiter; routes under /api, the dashboard's static files at /."""

import asyncio
import logging
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles
from sqlalchemy.orm import Session

import storage
from backend import docs, errors
from backend.routes import (
    admin,
    auth,
    events,
    fhir,
    health,
    patients,
    personalizers,
    reports,
    sessions,
    task,
    view,
)
from backend.runner import SessionRunner
from backend.scene import SceneView, session_info
from backend.security import SignInLimiter
from backend.settings import Settings, get_settings

log = logging.getLogger(__name__)
STATIC = Path(__file__).resolve().parent.parent / "frontend_static"


def bootstrap_admin(db: Session, settings: Settings) -> None:
    """The first admin, from the environment, while there is no clinician at all."""
    if storage.count_clinicians(db) or not (settings.admin_email and settings.admin_password):
        return
    admin = storage.create_clinician(
        db,
        settings.admin_email,
        settings.admin_password.get_secret_value(),
        "Administrator",
        storage.Role.admin,
    )
    storage.audit(db, "create-clinician", None, detail={"clinician_id": admin.id, "first": True})
    db.commit()
    log.info("created the first admin, %s", admin.email)


def _with_db(app: FastAPI, query, *args):
    with app.state.sessions() as db:
        return query(db, *args)


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        engine = storage.make_engine(settings.database_url)
        await asyncio.to_thread(storage.upgrade, engine)
        app.state.sessions = storage.make_sessionmaker(engine)
        with app.state.sessions() as db:
            bootstrap_admin(db, settings)
        app.state.sign_in_limiter = SignInLimiter(
            settings.sign_in_attempts, settings.sign_in_window_s
        )
        app.state.runner = SessionRunner(app.state.sessions, asyncio.get_running_loop())
        app.state.scene = SceneView(
            settings.host,
            settings.viser_port,
            settings.signing_key(),
            lambda session_id: _with_db(app, session_info, session_id),
        )
        app.state.runner.on_iteration.append(app.state.scene.recorded)
        await app.state.runner.start()
        if settings.demo:
            from backend import demo

            await asyncio.to_thread(demo.prepare, app, settings)
        try:
            yield
        finally:
            await app.state.runner.stop()
            app.state.scene.stop()
            engine.dispose()

    app = FastAPI(
        title="SynergyFit",
        summary="Fit a synergistic prosthetic elbow to a patient, reach by reach.",
        version="0.1.0",
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
    )
    app.dependency_overrides[get_settings] = lambda: settings
    errors.install(app)
    docs.install(app)
    for module in (
        health,
        auth,
        admin,
        patients,
        personalizers,
        sessions,
        task,
        events,
        view,
        reports,
    ):
        app.include_router(module.router)
    app.include_router(fhir.router)
    if (STATIC / "index.html").exists():
        app.mount("/", StaticFiles(directory=STATIC, html=True), name="dashboard")
    return app
