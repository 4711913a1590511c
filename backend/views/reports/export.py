"""A session's raw data: CSV of every reach, JSON of the session and every iteration.

The CSV is what a spreadsheet opens cleanly: one row a reach (discarded ones included), every
scalar column, round-tripping exactly (floats as Python's shortest repr, which parses back to
the same IEEE double; an empty cell is a NULL; booleans are ``true``/``false``), then the
patient's code and a failed reach's reason (the words every view shows,
`backend.schemas.discard_reason`). The nested
columns (``personalizer_state``, ``task_state``, ``trajectory``: kilobytes a row, a
trajectory near a spreadsheet's 32,767-character cell limit) are in the JSON only, which
carries every stored column of every iteration.

The JSON also holds the session row (all settings, the seed, the full subject parameters and
the final personalizer and task state), the patient's id and code, the clinician and the
personalized synergy. That is enough to re-run a simulated session exactly: build the
personalizer from ``tuning`` and ``personalizer_settings`` (``theta_0`` included),
kept to the session's range (``theta_min``, ``theta_max``, ``max_step``, with
`personalizer.registry.create`'s ``safe_range``), and the simulated patient from ``subject``
and ``seed`` (`backend.live.task_sources.initial_task_state`), then take
``planned_iterations`` reaches, stepping the personalizer as the live path does
(`personalizer.one_session`: the scalar update where the algorithm has one, which agrees with
the batched class to 1e-9 but not always to the last bit).
Only the patient's code identifies them; their display name and notes stay out of an export.
"""

import csv
import io
import json
from datetime import datetime
from importlib import metadata
from typing import Any

from sqlalchemy import inspect

from backend.schemas import discard_reason
from backend.views.reports.data import SessionReport
from storage import FittingSession, Iteration

FORMAT = "synergyfit.session-export"
FORMAT_VERSION = 1
_NESTED = ("personalizer_state", "task_state", "trajectory", "lsl_clock")
STORED_FIELDS = tuple(a.key for a in inspect(Iteration).column_attrs if a.key not in _NESTED)
"""The stored scalar columns, in the table's order."""
CSV_FIELDS = (*STORED_FIELDS, "patient_code", "failure_reason")
"""The CSV's columns: the stored ones, then who (the patient's code) and why a reach failed."""
_PRIVATE = ("device_token_hash",)


def columns(row: Iteration | FittingSession) -> dict[str, Any]:
    """Every stored column of a row, by attribute name (secrets left out)."""
    return {
        a.key: getattr(row, a.key) for a in inspect(type(row)).column_attrs if a.key not in _PRIVATE
    }


def _json_default(value: object) -> str:
    if isinstance(value, datetime):
        return value.isoformat()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def _dumps(value: object, **kwargs: Any) -> str:
    return json.dumps(value, default=_json_default, allow_nan=False, ensure_ascii=False, **kwargs)


def _cell(value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, datetime):
        return value.isoformat()
    return str(value)


def session_csv(report: SessionReport) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(CSV_FIELDS)
    for row in report.iterations:
        values = columns(row) | {
            "patient_code": report.patient.code,
            "failure_reason": discard_reason(row.end_error_cm, row.reach_time_s)
            if row.discarded
            else None,
        }
        writer.writerow([_cell(values[name]) for name in CSV_FIELDS])
    return out.getvalue()


def session_json(report: SessionReport) -> str:
    synergy = report.synergy
    document = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "software": {"synergyfit": metadata.version("synergyfit")},
        "exported_at": report.provenance.generated_at,
        "exported_by": report.provenance.generated_by,
        "clinic": report.provenance.clinic,
        "patient": {"id": report.patient.id, "code": report.patient.code},
        "clinician": {"id": report.clinician.id, "display_name": report.clinician.display_name},
        "session": columns(report.session),
        "result": report.result,
        "personalized_synergy": None
        if synergy is None
        else {
            "theta": synergy.theta,
            "accepted_by_id": synergy.accepted_by_id,
            "created_at": synergy.created_at,
        },
        "notes": [
            {"at": note.at, "author": author, "text": note.text} for note, author in report.notes
        ],
        "iterations": [columns(row) for row in report.iterations],
    }
    return _dumps(document, indent=1)
