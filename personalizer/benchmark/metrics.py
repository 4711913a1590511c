"""The benchmark's figures for a set of sessions: one `Summary` row from a `Trajectory`.

Over the sessions of one group, personalizer and noise level:

- ``within``: share of sessions whose final θ̂ is within ±`BAND` of the final θ*;
- ``settle_iteration``: median reach from which θ̂ (the estimate before that reach) enters
  the band around that reach's θ* and stays (None when more than half never settle);
- ``final_error``: median final |θ̂ − θ*|;
- ``regret`` / ``regret_p90``: median / 90th percentile of Σ_i (u_i(θ*_i) − u_i(θ_i)) over the
  applied θ_i, on the noise-free map of each reach (score·reaches);
- ``regret_ratio``: ``regret`` over the oracle's in the same group and noise (None without
  an oracle row);
- ``coverage``: share of sessions whose final θ* lies within θ̂ ± 2 sd of the reported
  uncertainty (None for a personalizer that reports none);
- ``max_step``: largest |θ_{i+1} − θ_i| of any session; ``out_of_range``: reaches whose θ or θ̂
  left the session's range (0.8–2.4 unless the group sets another; must be 0);
- ``converged``: share of sessions whose final verdict (`personalizer.verdict`) is
  ``converged``; ``precision``: of those, the share within ±`BAND` (None when none);
- ``stop_reach``: median reach at which a session that stops when confident
  (`verdict.stopped`) ends (the planned count when it never is); ``within_at_stop``: share
  of sessions within ±`BAND` of θ* at the reach where they stop.
"""

import dataclasses

import numpy as np

from personalizer import task, verdict
from personalizer.simulate import Trajectory

BAND = 0.1
"""θ units: a session has found θ* when θ̂ is this close."""


@dataclasses.dataclass(frozen=True)
class Summary:
    subject: str
    """The group: a subject, population or scenario (with its population seed)."""
    personalizer: str
    runs: int
    within: float
    settle_iteration: float | None
    final_error: float
    regret: float
    regret_p90: float
    max_step: float
    out_of_range: int
    coverage: float | None
    converged: float
    precision: float | None
    stop_reach: float
    within_at_stop: float
    noise_scale: float = 1.0
    regret_ratio: float | None = None


def settle_reach(traj: Trajectory) -> np.ndarray:
    """Per session, the reach from which θ̂ stays within the band (inf: ends outside)."""
    estimates = np.vstack([traj.initial_theta_hat[None], traj.theta_hat])[:-1]
    outside = np.abs(estimates - traj.theta_star) > BAND
    final = np.abs(traj.theta_hat[-1] - traj.theta_star[-1]) <= BAND
    # the reach after the last one outside the band; a session ending outside never settled
    last_outside = np.where(outside.any(axis=0), len(outside) - np.argmax(outside[::-1], 0), 0)
    return np.where(final, last_outside + 1, np.inf)


def stops(
    verdicts: np.ndarray, error: np.ndarray, rule: verdict.Rule = verdict.DEFAULT
) -> tuple[np.ndarray, np.ndarray]:
    """Per session, the row at which it ends when it stops once confident under `rule`
    (`verdict.stopped`; the last row when it never is), and whether its |θ̂ − θ*| (`error`,
    arrays (reaches, sessions)) is within ±`BAND` there."""
    stopped = verdict.stopped(verdicts, rule)
    stop = np.where(stopped.any(axis=0), np.argmax(stopped, axis=0), len(stopped) - 1)
    return stop, error[stop, np.arange(error.shape[1])] <= BAND


def summarise(
    subject: str,
    personalizer: str,
    traj: Trajectory,
    noise_scale: float = 1.0,
    probe_amplitude: float = 0.0,
    theta_range: tuple[float, float] = (task.THETA_MIN, task.THETA_MAX),
) -> Summary:
    """One row for the sessions of `traj` (arrays (reaches, sessions)) run in `theta_range`."""
    error = np.abs(traj.theta_hat - traj.theta_star)
    within = error[-1] <= BAND
    regret = traj.regret.sum(axis=0)
    settle = float(np.median(settle_reach(traj)))
    sd = traj.uncertainty[-1]
    reported = ~np.isnan(sd)
    lo, hi = theta_range
    out = sum(int(np.sum(~((lo <= a) & (a <= hi)))) for a in (traj.theta, traj.theta_hat))
    e = verdict.evidence(
        traj.theta_hat,
        traj.uncertainty,
        traj.theta,
        traj.score,
        probe_amplitude=probe_amplitude,
        theta_min=lo,
        theta_max=hi,
    )
    converged = e.verdict[-1] == 1
    stop, at_stop = stops(e.verdict, error)
    return Summary(
        subject=subject,
        personalizer=personalizer,
        runs=error.shape[1],
        within=float(np.mean(within)),
        settle_iteration=settle if np.isfinite(settle) else None,
        final_error=float(np.median(error[-1])),
        regret=float(np.median(regret)),
        regret_p90=float(np.percentile(regret, 90)),
        max_step=float(np.abs(np.diff(traj.theta, axis=0)).max(initial=0.0)),
        out_of_range=out,
        coverage=float(np.mean(error[-1][reported] <= 2 * sd[reported]))
        if reported.any()
        else None,
        converged=float(np.mean(converged)),
        precision=float(np.mean(within[converged])) if converged.any() else None,
        stop_reach=float(np.median(stop + 1)),
        within_at_stop=float(np.mean(at_stop)),
        noise_scale=noise_scale,
    )


def with_ratios(rows: list[Summary], oracle: str) -> list[Summary]:
    """Each row with its regret over the `oracle` row's of the same group and noise."""
    floor = {(r.subject, r.noise_scale): r.regret for r in rows if r.personalizer == oracle}
    return [
        dataclasses.replace(r, regret_ratio=r.regret / floor[r.subject, r.noise_scale])
        if floor.get((r.subject, r.noise_scale), 0) > 0
        else r
        for r in rows
    ]
