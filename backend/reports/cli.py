"""`synergyfit report`: a session's or a patient's PDF, straight from the database.

Reads the database the service writes (``--database-url``, else ``$SYNERGYFIT_DATABASE_URL``,
else the default SQLite file) and audits the export like the service does, with no clinician
(the command line is the system acting).
"""

import argparse
import sys
from pathlib import Path

from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session

import storage
from backend.settings import Settings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--session", type=int, metavar="ID", help="a session report")
    which.add_argument("--patient", metavar="CODE", help="a patient report")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE.pdf")
    parser.add_argument("--database-url", help="default $SYNERGYFIT_DATABASE_URL or SQLite")
    parser.set_defaults(handler=report)


def _render(db: Session, args: argparse.Namespace, clinic: str) -> tuple[bytes, int, int | None]:
    """(the PDF, its patient's id, its session's id or None for a patient report)."""
    from backend.reports import data, patient_pdf, session_pdf  # matplotlib: not for --help

    provenance = data.Provenance(clinic, "synergyfit report (command line)")
    if args.session is not None:
        found = data.session_report(db, args.session, provenance)
        return session_pdf.render(found), found.patient.id, found.session.id
    patient = storage.get_patient_by_code(db, args.patient)
    return patient_pdf.render(data.patient_report(db, patient, provenance)), patient.id, None


def report(args: argparse.Namespace) -> int:
    settings = Settings(**({"database_url": args.database_url} if args.database_url else {}))
    engine = storage.make_engine(settings.database_url)
    try:
        with storage.make_sessionmaker(engine)() as db:
            body, patient_id, session_id = _render(db, args, settings.clinic_name)
            args.out.write_bytes(body)
            of = "patient" if session_id is None else "session"
            detail = {"format": "pdf", "of": of, "via": "command line"}
            storage.audit(
                db, "export", None, patient_id=patient_id, session_id=session_id, detail=detail
            )
            db.commit()
    except (storage.NotFound, OperationalError) as error:
        print(f"synergyfit report: {error}", file=sys.stderr)
        return 1
    finally:
        engine.dispose()
    print(f"wrote {args.out}")
    return 0
