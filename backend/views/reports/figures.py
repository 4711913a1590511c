"""The reports' plots: matplotlib figures, handed to reportlab as vector drawings.

Each figure is drawn with matplotlib's object API (no pyplot: no global state, safe in the
service's worker threads) with the Agg backend, and saved as a one-page PDF of its own (vector
paths and glyphs) that `layout` stamps into the report page, so the report's plots are
vectors, not pixels. Titles sit above a plot and legends below it, so
neither hides data or the safe bounds.
"""

import io
from collections.abc import Sequence

import matplotlib
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from backend.views.reports.data import MOVING_AVERAGE_REACHES, PatientReport, SessionReport
from personalizer import preference_map
from personalizer.preference_map import PreferenceMap

matplotlib.use("Agg")

WIDTH_IN = 6.7
"""The text width of an A4 page with the reports' margins, in inches."""
STYLE = {
    "font.size": 8,
    "axes.titlesize": 9,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "legend.frameon": False,
    "legend.fontsize": 7.5,
    "pdf.fonttype": 3,  # see to_pdf
}
THETA_COLOUR, THETA_HAT_COLOUR, RESULT_COLOUR = "#1f77b4", "#d62728", "#2ca02c"
DISCARDED_COLOUR, BOUNDS_COLOUR, HELD_COLOUR = "#ff7f0e", "#888888", "#9467bd"
SCORE_LIMITS = (0, 210)
Bounds = tuple[float, float]
"""A session's safe θ range (lowest, highest)."""


def theta_limits(bounds: Bounds) -> Bounds:
    """The θ axis: the safe range and a margin beyond it."""
    return bounds[0] - 0.1, bounds[1] + 0.1


def to_pdf(fig: Figure) -> bytes:
    """The figure as a one-page vector PDF.

    Its text is in Type 3 fonts (matplotlib's default): fast to write, but not extractable.
    Type 42 would make the plots' words searchable too, at ~0.5 s of font subsetting per
    figure; the report's own text (every number a plot shows that matters) is searchable.
    """
    out = io.BytesIO()
    with matplotlib.rc_context(STYLE):
        fig.savefig(out, format="pdf", metadata={"Creator": "SynergyFit", "CreationDate": None})
    return out.getvalue()


def _axes(height_in: float) -> tuple[Figure, Axes]:
    fig = Figure(figsize=(WIDTH_IN, height_in), layout="constrained")
    return fig, fig.add_subplot()


def _label(fig: Figure, ax: Axes, title: str, ncols: int = 3) -> None:
    ax.set_title(title, loc="left")
    fig.legend(*ax.get_legend_handles_labels(), loc="outside lower center", ncols=ncols)


def _safe_bounds(ax: Axes, bounds: Bounds, axis: str = "y") -> None:
    """Shade what lies outside the safe θ range, and mark its bounds."""
    span, line = (ax.axhspan, ax.axhline) if axis == "y" else (ax.axvspan, ax.axvline)
    (low, high), (theta_min, theta_max) = theta_limits(bounds), bounds
    span(low, theta_min, color=BOUNDS_COLOUR, alpha=0.15, lw=0)
    span(theta_max, high, color=BOUNDS_COLOUR, alpha=0.15, lw=0)
    for bound in bounds:
        line(bound, color=BOUNDS_COLOUR, lw=0.8, ls="--")
    label = f"safe bounds [{theta_min:g}, {theta_max:g}]"
    ax.plot([], [], color=BOUNDS_COLOUR, lw=0.8, ls="--", label=label)


def theta_figure(report: SessionReport) -> Figure:
    """θ applied on each reach and θ̂ after it, inside the safe bounds."""
    with matplotlib.rc_context(STYLE):
        fig, ax = _axes(2.8)
        rows = report.iterations
        index = [r.index for r in rows]
        _safe_bounds(ax, report.bounds)
        hat = [r.theta_hat for r in rows]
        ax.plot(index, hat, color=THETA_HAT_COLOUR, lw=1.8, label=r"$\hat\theta$ after the reach")
        theta = [r.theta for r in rows]
        ax.plot(index, theta, color=THETA_COLOUR, lw=0.7, label=r"$\theta$ applied")
        if report.discarded:
            ax.plot(
                [r.index for r in report.discarded],
                [r.theta for r in report.discarded],
                "x",
                color=DISCARDED_COLOUR,
                ms=5,
                label="discarded reach",
            )
        for k, (first, last) in enumerate(report.held_stretches):
            label = "θ held by the clinician" if k == 0 else None
            ax.axvspan(first - 0.5, last + 0.5, color=HELD_COLOUR, alpha=0.18, lw=0, label=label)
        if report.session.result is not None:
            result = report.result["theta"]
            ax.axhline(
                result, color=RESULT_COLOUR, lw=1, ls=":", label=f"recommended θ {result:.3f}"
            )
        limits = theta_limits(report.bounds)
        ax.set(xlabel="reach", ylabel=r"$\theta$", ylim=limits, xlim=(0.5, len(rows) + 0.5))
        _label(fig, ax, r"Synergy $\theta$ over the session")
    return fig


def score_figure(report: SessionReport) -> Figure:
    """Each scored reach's score, its moving average, and where reaches were discarded."""
    index = [r.index for r in report.scored]
    scores = [r.score for r in report.scored]
    inside = all(SCORE_LIMITS[0] <= s <= SCORE_LIMITS[1] for s in scores)
    ylim = SCORE_LIMITS if inside or not scores else _padded(np.array(scores))
    with matplotlib.rc_context(STYLE):
        fig, ax = _axes(2.6)
        ax.plot(index, scores, ".", color=THETA_COLOUR, ms=3.5, label="score of a reach")
        average = f"moving average ({MOVING_AVERAGE_REACHES} scored reaches)"
        ax.plot(index, report.score_moving_average(), color=THETA_HAT_COLOUR, lw=1.6, label=average)
        if report.discarded:
            ax.vlines(
                [r.index for r in report.discarded],
                *ylim,
                color=DISCARDED_COLOUR,
                lw=1,
                alpha=0.7,
                label="discarded reach (no score)",
            )
        xlim = (0.5, len(report.iterations) + 0.5)
        ax.set(xlabel="reach", ylabel="score J", ylim=ylim, xlim=xlim)
        _label(fig, ax, "Score over the session")
    return fig


def _padded(score: np.ndarray) -> tuple[float, float]:
    """A score axis around `score`, with a margin (scores of another scale than the paper's: a
    session recorded elsewhere, a cost read as its negative)."""
    span = max(np.ptp(score), 20.0)
    return score.min() - 0.15 * span, score.max() + 0.15 * span


def _binned(theta: np.ndarray, score: np.ndarray, bins: int = 8) -> np.ndarray:
    """Rows (mean θ, mean score, SD of score) per θ bin with at least 3 reaches."""
    edges = np.histogram_bin_edges(theta, bins=bins)
    which = np.clip(np.digitize(theta, edges) - 1, 0, bins - 1)
    groups = [(theta[which == b], score[which == b]) for b in range(bins)]
    rows = [(t.mean(), s.mean(), s.std(ddof=1)) for t, s in groups if len(t) >= 3]
    return np.array(rows).reshape(-1, 3)


def map_figure(report: SessionReport) -> Figure:
    """The fitted preference map over the session's (θ, score) pairs, as in the paper."""
    theta = [r.theta for r in report.scored]
    return preference_figure(theta, [r.score for r in report.scored], report.bounds)


def preference_figure(theta: Sequence[float], score: Sequence[float], bounds: Bounds) -> Figure:
    """The preference map fitted to (θ, score) pairs, over them, on the safe range `bounds`."""
    fitted = preference_map.fit(theta, score)
    theta, score = np.asarray(theta, dtype=float), np.asarray(score, dtype=float)
    with matplotlib.rc_context(STYLE):
        fig, ax = _axes(3.6)
        _safe_bounds(ax, bounds, "x")
        ax.plot(theta, score, ".", color=BOUNDS_COLOUR, ms=3, alpha=0.7, label="reach (θ, score)")
        bins = _binned(theta, score)
        if len(bins):
            ax.errorbar(
                bins[:, 0],
                bins[:, 1],
                yerr=bins[:, 2],
                fmt="o",
                color=THETA_COLOUR,
                ms=4,
                capsize=2,
                lw=1,
                label="mean ± SD in a θ bin",
            )
        if fitted is not None:
            _draw_fit(ax, fitted, theta_limits(bounds))
        ax.set(xlabel=r"$\theta$", ylabel="score J", xlim=theta_limits(bounds), ylim=_padded(score))
        _label(fig, ax, "Fitted preference map  u(θ) = λ0·θ² + λ1·θ + λ2")
    return fig


def _draw_fit(ax: Axes, fitted: PreferenceMap, limits: Bounds) -> None:
    level = f"{fitted.confidence:.0%}"
    grid = np.linspace(*limits, 400)
    inside = (grid >= fitted.theta_range[0]) & (grid <= fitted.theta_range[1])
    lower, upper = fitted.band(grid)
    band = f"{level} confidence band"
    for where, alpha, label in ((inside, 0.2, band), (~inside, 0.07, None)):
        ax.fill_between(
            grid, lower, upper, where=where, color=THETA_HAT_COLOUR, alpha=alpha, lw=0, label=label
        )
    u = fitted.value(grid)
    curve = "fitted map (score vs θ applied)"
    ax.plot(grid, np.where(inside, u, np.nan), color="black", lw=1.4, label=curve)
    outside = np.where(inside, np.nan, u)
    ax.plot(grid, outside, color="black", lw=1, ls=":", label="fitted map, extrapolated")
    star = fitted.theta_star
    if star is not None and limits[0] <= star <= limits[1]:
        label = f"optimum θ* {star:.3f}, interval undetermined"
        if fitted.theta_star_interval is not None:
            ax.axvspan(*fitted.theta_star_interval, color=RESULT_COLOUR, alpha=0.12, lw=0)
            label = f"optimum θ* {star:.3f}, {level} interval"
        ax.axvline(star, color=RESULT_COLOUR, lw=1.4, ls="-.", label=label)


HISTORY_MARKERS = {
    "converged": ("o", THETA_COLOUR, "converged"),
    "not-converged": ("o", "white", "not converged"),
    "not-found": ("v", "white", "not found"),
}
"""How each verdict is drawn: marker, fill, legend."""


def history_figure(report: PatientReport) -> Figure:
    """Every ended session's result in time order, drawn by verdict (rejected ones crossed
    out), and the accepted θ as a step line: what the patient's θ was after each session."""
    ended = [s for s in reversed(report.sessions) if s.result is not None]
    accepted = {s.session_id: s.theta for s in report.synergies if s.revoked_at is None}
    with matplotlib.rc_context(STYLE):
        fig, ax = _axes(2.8)
        _safe_bounds(ax, report.bounds)
        order = np.arange(1, len(ended) + 1)
        current, steps = None, []
        for s in ended:
            current = accepted.get(s.id, current)
            steps.append(np.nan if current is None else current)
        ax.step(order, steps, where="post", color=RESULT_COLOUR, lw=1.4, label="accepted θ")
        for verdict, (marker, fill, label) in HISTORY_MARKERS.items():
            mine = [
                (k, s) for k, s in zip(order, ended, strict=True) if s.result["verdict"] == verdict
            ]
            if mine:
                ax.plot(
                    [k for k, _ in mine],
                    [s.result["theta"] for _, s in mine],
                    marker,
                    ls="",
                    mfc=fill,
                    color=THETA_COLOUR,
                    label=f"result, {label}",
                )
        rejected = [(k, s) for k, s in zip(order, ended, strict=True) if s.accepted is False]
        if rejected:
            ax.plot(
                [k for k, _ in rejected],
                [s.result["theta"] for _, s in rejected],
                "x",
                ms=9,
                color=DISCARDED_COLOUR,
                label="rejected",
            )
        labels = [f"#{s.id}\n{s.ended_at:%Y-%m-%d}" for s in ended]
        ax.set_xticks(order, labels)
        ax.set(ylabel="θ", ylim=theta_limits(report.bounds), xlim=(0.5, len(order) + 0.5))
        ax.set_xlabel("session, ended on")
        _label(fig, ax, "Results and the accepted θ, session by session")
    return fig
