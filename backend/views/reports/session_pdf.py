"""The session report: who, when, what was run, what it found, and the evidence for it.

The first page is the clinician's: the session, its result (θ, interval, verdict, what to do,
the decision), the notes and a signature line. Then θ and score over the reaches and the
failed reaches (listed, never dropped silently); the technical detail (the personalizer's
settings, the fitted preference map and its statistics) is an appendix.
"""

from collections.abc import Sequence

from reportlab.lib.units import mm
from reportlab.platypus import (
    CondPageBreak,
    Flowable,
    KeepTogether,
    PageBreak,
    Spacer,
    Table,
    TableStyle,
)

from backend.schemas import discard_reason
from backend.views.reports import figures, layout
from backend.views.reports.data import SessionReport
from backend.views.reports.layout import key_values, table, text
from backend.views.reports.summary import facts, heading, notes, optimum, result, undetermined
from personalizer.task import COMPLETION_RADIUS_CM, REACH_TIME_MAX_S


def _setting(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, list | tuple):
        return ", ".join(_setting(v) for v in value)
    return "none" if value is None else str(value)


def _settings(report: SessionReport) -> Flowable:
    """Every setting (name, value), in two side-by-side columns read top to bottom."""
    s = report.session
    every = {**s.personalizer_settings, "theta_min": s.theta_min, "theta_max": s.theta_max}
    pairs = [(name, _setting(v)) for name, v in sorted((every | {"max_step": s.max_step}).items())]
    half = (len(pairs) + 1) // 2
    right = pairs[half:] + [("", "")] * (2 * half - len(pairs))
    rows = [(*a, *b) for a, b in zip(pairs[:half], right, strict=True)]
    return table(rows, (40 * mm, 47 * mm, 40 * mm, 47 * mm), label_columns=(0, 2))


def _map_notes(report: SessionReport) -> list[str]:
    fitted = report.preference_map
    notes = [
        f"The result on the first page (θ {report.result['theta']:.3f}) is the method's own "
        "estimate, made reach by reach. This map is a second reading of the same scores, made "
        "afterwards without the method's model, so its θ* and interval may differ; where they "
        "differ much, the scores leave θ* uncertain.",
        f"Least-squares fit of u(θ) = λ·[θ², θ, 1] to the {fitted.reaches} scored reaches, each "
        "score paired with the θ applied on its reach (coefficients ± one standard error). The "
        f"band is the {fitted.confidence:.0%} confidence band of the mean map from the parameter "
        "covariance σ̂²(XᵀX)⁻¹, paler where it extrapolates beyond the θ reached. Points with "
        "whiskers are the mean ± SD of the score in θ bins, as in the paper's map figure.",
        "θ* and its interval (shaded green) come from refits: the score against the θ of its own "
        "reach and of the one before, each with and without terms for a patient still learning, "
        "averaged by their evidence (BIC), with a covariance robust to noise that grows with the "
        f"score; Fieller's {fitted.confidence:.0%} interval (unlike the delta method's, longer on "
        "the flatter side), widened by how far a refit near θ* moves θ* beyond its noise.",
    ]
    found = fitted.optimum
    if found is not None:
        notes.append(
            f"Evidence weight of the previous reach's θ {found.lag_weight:.2f}, of learning "
            f"{found.learning_weight:.2f}."
        )
    star = fitted.theta_star
    if star is not None and not fitted.theta_range[0] <= star <= fitted.theta_range[1]:
        notes.append(f"θ* = {star:.3f} lies outside the θ the session reached: an extrapolation.")
    low, high = report.bounds
    if star is not None and not low <= star <= high:
        notes.append(f"θ* lies outside the session's safe range [{low:g}, {high:g}].")
    if star is not None and fitted.theta_star_interval is None:
        notes.append(
            f"No interval is given: {undetermined(fitted)}. θ* is poorly determined; any "
            "interval would understate it."
        )
    return notes


def _map(report: SessionReport) -> list[Flowable]:
    fitted = report.preference_map
    if fitted is None:
        return [text("No map was fitted: it needs at least 4 scored reaches at 3 or more θ.")]
    se = [fitted.covariance[k][k] ** 0.5 for k in range(3)]
    coefficients = ",   ".join(f"{v:.1f} ± {e:.1f}" for v, e in zip(fitted.lam, se, strict=True))
    low, high = fitted.theta_range
    rows = [
        ("Coefficients λ0, λ1, λ2", coefficients),
        ("Optimum θ*", optimum(fitted)),
        ("Residual SD σ̂", f"{fitted.residual_sd:.1f} score points"),
        ("Fitted pairs", f"{fitted.reaches} scored reaches, θ from {low:.3f} to {high:.3f}"),
    ]
    notes = [text(note, "small") for note in _map_notes(report)]
    return [
        layout.FigureSlot(figures.map_figure(report)),
        key_values(rows),
        Spacer(0, 2 * mm),
        *notes,
    ]


def _discarded(report: SessionReport) -> list[Flowable]:
    if not report.discarded:
        return [text("No reach was discarded.")]
    rows: list[Sequence[str]] = [("reach", "θ", "why", "received")]
    rows += [
        (
            str(r.index),
            f"{r.theta:.3f}",
            discard_reason(r.end_error_cm, r.reach_time_s),
            report.provenance.at(r.received_at),
        )
        for r in report.discarded
    ]
    count = len(report.discarded)
    return [
        text(
            f"{count} {'reach' if count == 1 else 'reaches'} failed: took over "
            f"{REACH_TIME_MAX_S:g} s, or reported failed by the task (a miss of the "
            f"{COMPLETION_RADIUS_CM:g} cm zone is named beside it). A failed reach is not scored, "
            "not seen by the personalizer, and repeated at the same θ."
        ),
        table(rows, (13 * mm, 16 * mm, 96 * mm, 49 * mm), header=True),
    ]


def _signature() -> Flowable:
    """Lines for the reviewing clinician's name, the date and a signature."""
    line = ""
    signature = Table(
        [
            [text("Reviewed by", "cell"), line, text("Date", "cell"), line],
            [text("Signature", "cell"), line, "", ""],
        ],
        colWidths=(28 * mm, 70 * mm, 14 * mm, 42 * mm),
        rowHeights=(11 * mm, 11 * mm),
        hAlign="LEFT",
    )
    signature.setStyle(
        TableStyle(
            [
                ("VALIGN", (0, 0), (-1, -1), "BOTTOM"),
                ("LINEBELOW", (1, 0), (1, 1), 0.6, layout.GRID),
                ("LINEBELOW", (3, 0), (3, 0), 0.6, layout.GRID),
            ]
        )
    )
    return signature


def story(report: SessionReport) -> list[Flowable]:
    parts = [
        text(f"Fitting session report — patient {report.patient.code}", "title"),
        heading("Session"),
        facts(report),
        heading("Result"),
        *result(report),
        heading("Notes"),
        *notes(report),
        KeepTogether([heading("Review"), _signature()]),
        PageBreak(),
    ]
    if report.iterations:
        parts += [
            heading("Over the session"),
            layout.FigureSlot(figures.theta_figure(report)),
            layout.FigureSlot(figures.score_figure(report)),
            text(
                f"θ is kept inside the session's safe bounds [{report.bounds[0]:g}, "
                f"{report.bounds[1]:g}] (shaded outside them).",
                "small",
            ),
        ]
    else:
        parts += [heading("Over the session"), text("No reach was recorded: nothing to plot.")]
    parts += [
        KeepTogether([heading("Failed reaches"), *_discarded(report)]),
        PageBreak(),
        text("Appendix: technical detail", "title"),
        heading("Personalizer settings"),
        _settings(report),
    ]
    if report.iterations:
        parts += [CondPageBreak(150 * mm), heading("Fitted preference map"), *_map(report)]
    return parts


def render(report: SessionReport) -> bytes:
    subject = f"patient {report.patient.code}, session #{report.session.id}"
    return layout.build(story(report), "Session report", subject, report.provenance)
