"""`synergyfit export-fhir`: a patient's record as a FHIR R4 Bundle, straight from the database.

Reads the database the service writes (``--database-url``, else ``$SYNERGYFIT_DATABASE_URL``,
else the default SQLite file) and audits the export as `synergyfit report` does.
"""

import argparse
from pathlib import Path

from sqlalchemy.orm import Session

import storage
from backend.settings import Settings
from backend.views.reports.cli import Exported, export_from_shell


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--patient", required=True, metavar="CODE", help="the patient's code")
    parser.add_argument("--out", type=Path, required=True, metavar="FILE.json")
    parser.add_argument("--database-url", help="default $SYNERGYFIT_DATABASE_URL or SQLite")
    parser.set_defaults(handler=export_fhir)


def _bundle(db: Session, args: argparse.Namespace, settings: Settings) -> Exported:
    from backend.views.fhir import bundle, record  # matplotlib (the reports): not for --help
    from backend.views.reports.data import Provenance

    patient = storage.get_patient_by_code(db, args.patient)
    provenance = Provenance(settings.clinic_name, "synergyfit export-fhir (command line)")
    found = bundle.patient_bundle(
        record.patient_record(db, patient, provenance), settings.fhir_patient_system
    )
    return Exported(found.model_dump_json(indent=2).encode(), "fhir", patient.id)


def export_fhir(args: argparse.Namespace) -> int:
    return export_from_shell(args, _bundle)
