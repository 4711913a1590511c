"""`synergyfit report`: a session's or a patient's PDF, straight from the database.

Reads the database the service writes (``--database-url``, else ``$SYNERGYFIT_DATABASE_URL``,
else the default SQLite file) and audits the export like the service does, with no clinician
(the command line is the system acting).
"""

import argparse
import dataclasses
import sys
from collections.abc import Callable
from pathlib import Path

from sqlalchemy.exc import OperationalError
from sqlalchemy.orm import Session

import storage
from backend.contracts import AuditAction
from backend.settings import Settings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--session", type=int, metavar="ID", help="a session report")
    which.add_argument("--patient", metavar="CODE", help="a patient report")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE.pdf")
    parser.add_argument("--database-url", help="default $SYNERGYFIT_DATABASE_URL or SQLite")
    parser.set_defaults(handler=report)


@dataclasses.dataclass(frozen=True)
class Exported:
    """A document built from the shell, and what it is of."""

    body: bytes
    format: str
    patient_id: int
    session_id: int | None = None
    """None for a patient's export."""


def _render(db: Session, args: argparse.Namespace, settings: Settings) -> Exported:
    from backend.views.reports import data, patient_pdf, session_pdf  # matplotlib: not for --help

    provenance = data.Provenance(
        settings.clinic_name, "synergyfit report (command line)", zone=settings.zone()
    )
    if args.session is not None:
        found = data.session_report(db, args.session, provenance)
        return Exported(session_pdf.render(found), "pdf", found.patient.id, found.session.id)
    patient = storage.get_patient_by_code(db, args.patient)
    body = patient_pdf.render(data.patient_report(db, patient, provenance))
    return Exported(body, "pdf", patient.id)


def export_from_shell(
    args: argparse.Namespace, build: Callable[[Session, argparse.Namespace, Settings], Exported]
) -> int:
    """Build an export from the database into `args.out` and audit it as the service does,
    with no clinician: the command line is the system acting."""
    settings = Settings(**({"database_url": args.database_url} if args.database_url else {}))
    engine = storage.make_engine(settings.database_url)
    try:
        with storage.make_sessionmaker(engine)() as db:
            exported = build(db, args, settings)
            args.out.write_bytes(exported.body)
            of = "patient" if exported.session_id is None else "session"
            storage.audit(
                db,
                AuditAction.export,
                None,
                patient_id=exported.patient_id,
                session_id=exported.session_id,
                detail={"format": exported.format, "of": of, "via": "command line"},
            )
            db.commit()
    except (storage.NotFound, OperationalError) as error:
        print(f"synergyfit {args.command}: {error}", file=sys.stderr)
        return 1
    finally:
        engine.dispose()
    print(f"wrote {args.out}")
    return 0


def report(args: argparse.Namespace) -> int:
    return export_from_shell(args, _render)
