"""`synergyfit export-fhir`: a patient's record as a FHIR R4 Bundle, straight from the database.

Reads the database the service writes (``--database-url``, else ``$SYNERGYFIT_DATABASE_URL``,
else the default SQLite file) and audits the export as the service does, with no clinician
(the command line is the system acting).
"""

import argparse
import sys
from pathlib import Path

from sqlalchemy.exc import OperationalError

import storage
from backend.settings import Settings


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--patient", required=True, metavar="CODE", help="the patient's code")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE.json")
    parser.add_argument("--database-url", help="default $SYNERGYFIT_DATABASE_URL or SQLite")
    parser.set_defaults(handler=export_fhir)


def export_fhir(args: argparse.Namespace) -> int:
    from backend.fhir import bundle, record  # matplotlib (the reports): not for --help
    from backend.reports.data import Provenance

    settings = Settings(**({"database_url": args.database_url} if args.database_url else {}))
    engine = storage.make_engine(settings.database_url)
    try:
        with storage.make_sessionmaker(engine)() as db:
            patient = storage.get_patient_by_code(db, args.patient)
            provenance = Provenance(settings.clinic_name, "synergyfit export-fhir (command line)")
            found = record.patient_record(db, patient, provenance)
            exported = bundle.patient_bundle(found, settings.fhir_patient_system)
            args.out.write_text(exported.model_dump_json(indent=2))
            detail = {"format": "fhir", "of": "patient", "via": "command line"}
            storage.audit(db, "export", None, patient_id=patient.id, detail=detail)
            db.commit()
    except (storage.NotFound, OperationalError) as error:
        print(f"synergyfit export-fhir: {error}", file=sys.stderr)
        return 1
    finally:
        engine.dispose()
    print(f"wrote {args.out}: {len(exported.entry)} resources")
    return 0
