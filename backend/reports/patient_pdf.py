"""The patient report: every session, the personalized θ over time, the latest session."""

from reportlab.lib.units import mm
from reportlab.platypus import CondPageBreak, Flowable

from backend import fitting
from backend.reports import figures, layout
from backend.reports.data import PatientReport
from backend.reports.layout import TEXT_WIDTH, key_values, table, text
from backend.reports.summary import facts, heading, result, when


def _patient(report: PatientReport) -> Flowable:
    p = report.patient
    body = ", ".join(
        f"{name} {value:g} cm"
        for name, value in (("upper arm", p.upper_arm_cm), ("forearm", p.forearm_cm))
        if value is not None
    )
    latest = report.synergies[-1] if report.synergies else None
    return key_values(
        [
            ("Clinic", report.provenance.clinic),
            ("Patient code", p.code),
            ("Side, segments", ", ".join(v for v in (p.side, body) if v) or "—"),
            ("Record created", when(p.created_at)),
            ("Sessions", f"{len(report.sessions)} ({len(report.synergies)} finished)"),
            (
                "Personalized θ now",
                f"{latest.theta:.3f}, from session #{latest.session_id} ({when(latest.created_at)})"
                if latest
                else "none yet: no session has finished",
            ),
        ]
    )


def _sessions(report: PatientReport) -> Flowable:
    rows = [("#", "created", "clinician", "task", "state", "scored", "θ", "converged")]
    for s in report.sessions:
        scored = fitting.scored_reaches(s)
        discarded = s.next_iteration - 1 - scored
        rows.append(
            (
                str(s.id),
                f"{s.created_at:%Y-%m-%d %H:%M}",
                report.clinicians[s.clinician_id].display_name,
                f"{s.task_kind}, {s.personalizer_kind}",
                str(s.state),
                f"{scored} of {s.planned_iterations}"
                + (f", {discarded} discarded" if discarded else ""),
                "—" if s.personalized_theta is None else f"{s.personalized_theta:.3f}",
                {None: "—", True: "yes", False: "no"}[s.converged],
            )
        )
    widths = (8 * mm, 31 * mm, 25 * mm, 35 * mm, 16 * mm, 23 * mm, 13 * mm)
    return table(rows, (*widths, TEXT_WIDTH - sum(widths)), header=True)


def story(report: PatientReport) -> list[Flowable]:
    parts: list[Flowable] = [
        text(f"Patient report — {report.patient.code}", "title"),
        heading("Patient"),
        _patient(report),
        heading("Sessions"),
    ]
    if not report.sessions:
        return [*parts, text("The patient has no fitting session yet.")]
    parts += [
        _sessions(report),
        text(
            "Scored: the reaches scored so far, of those planned; θ: the personalized θ.", "small"
        ),
        heading("Personalized θ over time"),
    ]
    if report.synergies:
        parts.append(layout.FigureSlot(figures.history_figure(report)))
    else:
        parts.append(text("No session has finished: no personalized θ yet."))
    latest = report.latest
    parts += [
        CondPageBreak(90 * mm),
        heading(f"Latest session: #{latest.session.id}"),
        facts(latest),
        *result(latest),
        text(
            f"Plots and the fitted map: the report of session #{latest.session.id}.",
            "small",
        ),
    ]
    return parts


def render(report: PatientReport) -> bytes:
    subject = f"patient {report.patient.code}"
    return layout.build(story(report), "Patient report", subject, report.provenance)
