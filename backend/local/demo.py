"""`synergyfit serve --demo`: something to watch on a fresh install.

A demo admin (unless the environment names the first admin), a demo patient, and a
simulated session running at one reach per second: the kinematic patient, so the 3D view
shows the arm reaching. The demo credentials are kept in ``<data_dir>/demo-credentials.txt``
(readable by its owner only) so every start can print them; nobody is signed in
automatically.
"""

import secrets

from fastapi import FastAPI
from sqlalchemy.orm import Session

import storage
from backend.live import lifecycle
from backend.schemas import SessionIn
from backend.settings import Settings
from storage import Role, SessionState, TaskKind

DEMO_EMAIL = "demo@synergyfit.example"
DEMO_PATIENT = "DEMO-001"


def demo_credentials(db: Session, settings: Settings) -> tuple[str, str] | None:
    """(email, password) of the demo admin, made on first use; None if an admin was given."""
    path = settings.data_dir / "demo-credentials.txt"
    if settings.admin_email:
        return None
    clinic = storage.first_clinic(db, settings.clinic_name)
    clinician = storage.get_clinician_by_email(db, DEMO_EMAIL, clinic_id=clinic.id)
    if path.exists() and clinician is not None:
        email, password = path.read_text().split()
        return email, password
    password = secrets.token_urlsafe(9)
    if clinician is None:
        storage.create_clinician(
            db, DEMO_EMAIL, password, "Demo clinician", Role.admin, clinic_id=clinic.id
        )
    else:
        storage.set_password(db, clinician.id, password)
    db.commit()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"{DEMO_EMAIL} {password}\n")
    path.chmod(0o600)
    return DEMO_EMAIL, password


def prepare(app: FastAPI, settings: Settings) -> None:
    with app.state.open_db() as db:
        credentials = demo_credentials(db, settings)
        email = credentials[0] if credentials else settings.admin_email
        clinic = storage.first_clinic(db, settings.clinic_name)
        clinician = storage.get_clinician_by_email(db, email, clinic_id=clinic.id)
        clinic_patients = storage.list_patients(db, clinic_id=clinician.clinic_id)
        patient = next((p for p in clinic_patients if p.code == DEMO_PATIENT), None)
        if patient is None:
            patient = storage.create_patient(
                db,
                DEMO_PATIENT,
                clinician.id,
                upper_arm_cm=30,
                forearm_cm=36,
                notes="Demo patient: a simulated seated arm (the kinematic task).",
            )
            db.commit()
        open_sessions = storage.list_sessions(
            db, patient_id=patient.id, states=(SessionState.running, SessionState.paused)
        )
        if not open_sessions:  # a new one; else go on with the open one
            body = SessionIn(task=TaskKind.kinematic, seed=1, speed=1.0)
            session = lifecycle.new_session(db, patient, clinician.id, body)
            storage.start_session(db, session.id)
        elif (session := open_sessions[0]).state == SessionState.paused:
            storage.resume_session(db, session.id)
        db.commit()
        app.state.simulations.wake(session.id)
    url = f"http://{settings.host}:{settings.port}/"
    print(f"\nSynergyFit is running at {url}", flush=True)
    if credentials:
        print(f"Demo sign-in: {credentials[0]} / {credentials[1]}", flush=True)
    print(f"Demo patient {DEMO_PATIENT} has a simulated session running.\n", flush=True)
