"""The FastAPI application: its lifespan owns the engine, the live path and its fan-out, the
simulations, the 3D view, the sign-in limit; routes under /api, the dashboard at /."""

import asyncio
import gc
import logging
from contextlib import asynccontextmanager
from pathlib import Path

from fastapi import FastAPI
from fastapi.staticfiles import StaticFiles
from sqlalchemy.orm import Session
from starlette.routing import Match, Mount
from starlette.types import Scope

import storage
from backend.api import docs, errors, headers
from backend.api.handoff import Handoff
from backend.api.routes import (
    admin,
    auth,
    constants,
    device,
    events,
    fhir,
    health,
    patients,
    personalizers,
    reports,
    sessions,
    view,
)
from backend.api.security import BoundedPool, SignInLimit
from backend.contracts import AuditAction
from backend.live import revocation
from backend.live.events import Dashboards, parse_event
from backend.live.fanout import Fanout, ThreadSubscriber
from backend.live.lifecycle import Lifecycle
from backend.live.presence import Presence
from backend.live.reach import Live
from backend.live.revocation import Revocations
from backend.live.simulations import Simulations
from backend.settings import Settings, get_settings
from backend.views.scene import SceneView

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
        clinic_id=storage.first_clinic(db, settings.clinic_name).id,
    )
    storage.audit(
        db, AuditAction.create_clinician, None, detail={"clinician_id": admin.id, "first": True}
    )
    db.commit()
    log.info("created the first admin, %s", admin.email)


def create_app(settings: Settings | None = None) -> FastAPI:
    settings = settings or get_settings()

    @asynccontextmanager
    async def lifespan(app: FastAPI):
        engine = storage.make_engine(settings.database_url, settings.lock_timeout_s)
        await asyncio.to_thread(storage.upgrade, engine)
        storage.use_password_profile(settings.password_hash_profile)
        if settings.password_hash_profile != storage.DEFAULT_PASSWORD_PROFILE:
            log.warning(
                "new passwords are hashed with the %r profile, which does not protect a stolen "
                "hash; a clinic's service keeps the default, %r",
                settings.password_hash_profile,
                storage.DEFAULT_PASSWORD_PROFILE,
            )
        app.state.open_db = storage.make_sessionmaker(engine)
        with app.state.open_db() as db:
            bootstrap_admin(db, settings)
        app.state.sign_in_limit = SignInLimit(
            settings.sign_in_attempts, settings.sign_in_address_attempts, settings.sign_in_window_s
        )
        app.state.passwords = BoundedPool(
            settings.password_workers, settings.password_queue, "password"
        )
        app.state.sign_in_counts = BoundedPool(2, 4 * settings.password_queue, "sign-in-count")
        app.state.revocations = Revocations(asyncio.get_running_loop())
        app.state.reach_threads = Handoff(asyncio.get_running_loop())
        fanout = Fanout(cross_process=storage.notify.crosses_processes(engine))
        app.state.live = Live(app.state.open_db, fanout, Presence())
        app.state.dashboards = Dashboards(asyncio.get_running_loop())
        fanout.subscribe(app.state.dashboards)
        app.state.scene = SceneView(
            settings.host,
            settings.viser_port,
            settings.signing_key(),
            app.state.open_db,
            api_port=settings.port,
        )
        app.state.revocations.on_revoke(app.state.scene.revoked)
        scene_feed = ThreadSubscriber(
            "3d-scene", app.state.scene.recorded, keep_up=True, wants=app.state.scene.wants
        )
        fanout.subscribe(scene_feed)
        listener = None
        if fanout.cross_process:  # every process's events, this one's too, in commit order

            def delivered(text: str) -> None:
                grant = revocation.grant_of(text)
                if grant is not None:
                    app.state.revocations.revoke(grant)
                else:
                    fanout.publish(parse_event(text))

            listener = storage.notify.Listener(engine, delivered, app.state.dashboards.drop_all)
            await asyncio.to_thread(listener.start)
        app.state.simulations = Simulations(app.state.open_db, app.state.live)
        app.state.lifecycle = Lifecycle(app.state.live, app.state.simulations)
        await app.state.simulations.start()
        if settings.demo:
            from backend.local import demo

            await asyncio.to_thread(demo.prepare, app, settings)
        # What start-up made lives as long as the process: keep it out of the collector's
        # full passes, which would otherwise walk it again every few hundred reaches.
        gc.collect()
        gc.freeze()
        try:
            yield
        finally:
            await app.state.simulations.stop()
            app.state.live.stop()
            app.state.reach_threads.stop()
            if listener is not None:
                await asyncio.to_thread(listener.stop)
            scene_feed.close()
            app.state.scene.stop()
            app.state.passwords.stop()
            app.state.sign_in_counts.stop()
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
    app.add_middleware(headers.SecurityHeaders, viser_port=settings.viser_port)
    for module in (
        health,
        auth,
        admin,
        patients,
        personalizers,
        sessions,
        device,
        events,
        view,
        reports,
        constants,
    ):
        app.include_router(module.router)
    app.include_router(fhir.router)
    if (STATIC / "index.html").exists():
        dashboard = DashboardMount("/", StaticFiles(directory=STATIC, html=True), name="dashboard")
        app.router.routes.append(dashboard)
    return app


class DashboardMount(Mount):
    """The dashboard at /, but never under /api/: a path there that no route serves is the
    API's own 404, or its 405 naming the methods the path has."""

    def matches(self, scope: Scope) -> tuple[Match, Scope]:
        if scope["type"] == "http" and scope["path"].startswith("/api/"):
            return Match.NONE, {}
        return super().matches(scope)
