"""A session's raw data: a clinical CSV of every reach, and a JSON of the session and every
iteration exactly as stored.

The CSV is what a clinician opens in a spreadsheet: one row a reach (failed ones included),
headed in the dashboard's words (the patient's code, the session, the reach, θ used, best θ so
far, the score, ...; `CSV_COLUMNS` maps each header to its stored column, and docs/data-model.md
lists them), every number rounded to what it is measured to (θ to 0.001, scores, centimetres
and seconds to 0.01), yes/no for the flags, the method's step in words and a failed reach's
reason in the words every view shows (`backend.schemas.discard_reason`). An empty cell is a
missing value. The nested columns (``personalizer_state``, ``task_state``, ``trajectory``:
kilobytes a row) are in the JSON only.

The JSON is the exact export, for a round trip or a re-run: every stored column of every
iteration, floats to the last bit (JSON's shortest repr parses back to the same IEEE double),
its trajectory (as stored: to a micro-unit, `storage.trajectories`) only when asked for, since
a session's trajectories are most of its bytes. It is written a page of iterations at a time
(`session_json` yields its pieces), so a long session never sits in memory whole.
It also holds the session row (all settings, the seed, the full subject parameters and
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
from collections.abc import Iterable, Iterator, Sequence
from datetime import datetime
from importlib import metadata
from typing import Any, NamedTuple

import msgspec
from sqlalchemy import inspect

from backend.schemas import discard_reason
from backend.views.reports.data import SessionReport
from storage import FittingSession, Iteration

FORMAT = "synergyfit.session-export"
FORMAT_VERSION = 2

MODE_WORDS = {
    "init": "Warming up",
    "gradient": "Gradient step",
    "newton": "Newton step",
    "explore": "Exploring",
    "exploit": "Closing in on the best theta",
}
"""The method's step at a reach (`personalizer.MODES`), as the dashboard words it."""


class Column(NamedTuple):
    header: str
    field: str
    """A stored column of `Iteration`, or ``patient_code`` / ``failure_reason``."""
    digits: int | None = None
    """Decimals a float is rounded to."""


CSV_COLUMNS = (
    Column("Patient code", "patient_code"),
    Column("Session", "session_id"),
    Column("Reach", "index"),
    Column("Theta used", "theta", 3),
    Column("Best theta so far", "theta_hat", 3),
    Column("Uncertainty of best theta (sd)", "uncertainty", 3),
    Column("Score", "score", 2),
    Column("Smoothed score", "filtered_score", 2),
    Column("End error (cm)", "end_error_cm", 2),
    Column("Reach time (s)", "reach_time_s", 2),
    Column("Failed", "discarded"),
    Column("Why it failed", "failure_reason"),
    Column("Theta held by the clinician", "held"),
    Column("What the method did", "mode"),
    Column("Slope of score against theta", "gradient", 3),
    Column("Bend of score against theta", "curvature", 3),
    Column("Recorded at (UTC)", "received_at"),
)
"""The clinical CSV's columns, in order: its header and the stored column it shows (every
stored scalar but the row's internal id)."""
_PRIVATE = ("device_token_hash",)
_FAST = msgspec.json.Encoder()


def columns(row: Iteration | FittingSession, *, trajectory: bool = True) -> dict[str, Any]:
    """Every stored column of a row, by attribute name (secrets left out; an iteration's
    trajectory too unless `trajectory`)."""
    left_out = _PRIVATE if trajectory else (*_PRIVATE, "trajectory")
    return {
        a.key: getattr(row, a.key) for a in inspect(type(row)).column_attrs if a.key not in left_out
    }


def _json_default(value: object) -> str:
    if isinstance(value, datetime):
        return value.isoformat()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def _dumps(value: object, **kwargs: Any) -> str:
    return json.dumps(value, default=_json_default, allow_nan=False, ensure_ascii=False, **kwargs)


def _cell(column: Column, value: object) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.{column.digits}f}"
    if isinstance(value, datetime):
        return value.isoformat(sep=" ", timespec="seconds").removesuffix("+00:00")
    if column.field == "mode":
        return MODE_WORDS.get(str(value), str(value))
    return str(value)


def session_csv(report: SessionReport) -> str:
    out = io.StringIO()
    writer = csv.writer(out, lineterminator="\n")
    writer.writerow(column.header for column in CSV_COLUMNS)
    for row in report.iterations:
        values = columns(row) | {
            "patient_code": report.patient.code,
            "failure_reason": discard_reason(row.end_error_cm, row.reach_time_s)
            if row.discarded
            else None,
        }
        writer.writerow([_cell(column, values[column.field]) for column in CSV_COLUMNS])
    return out.getvalue()


def session_json(
    report: SessionReport, pages: Iterable[Sequence[Iteration]], *, trajectories: bool = False
) -> Iterator[str]:
    """The JSON export in pieces: the session (built now), then its iterations from `pages`
    as they are read (one a line), each with its trajectory if `trajectories`, so that what
    is held at once is one page, however long the session."""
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
        "trajectories": trajectories,
        "iterations": [],  # last: its rows follow the rest
    }
    head, tail = _dumps(document, indent=1).rsplit("[]", 1)
    return _pieces(head + "[", pages, trajectories, "\n ]" + tail)


def _pieces(
    head: str, pages: Iterable[Sequence[Iteration]], trajectories: bool, tail: str
) -> Iterator[str]:
    yield head
    separator = "\n  "
    for page in pages:
        for row in page:
            yield separator + _row(row, trajectories)
            separator = ",\n  "
    yield tail


def _row(row: Iteration, trajectory: bool) -> str:
    """An iteration's JSON; its trajectory (tens of thousands of numbers) by msgspec, which
    writes the same shortest floats several times faster than `json`."""
    text = _dumps(columns(row, trajectory=False))
    if not trajectory:
        return text
    return f'{text[:-1]}, "trajectory": {_FAST.encode(row.trajectory).decode()}}}'
