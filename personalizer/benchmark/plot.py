"""The benchmark's figure: θ̂ and score over the reaches for subjects A and B (paper Figs. 9-10)."""

import numpy as np

from personalizer import registry
from personalizer.benchmark.suite import sessions, subject_group
from personalizer.patients import SUBJECTS


def plot(path: str, *, iterations: int, seeds: int, noise_scale: float, seed: int) -> None:
    """Every registered personalizer's median θ̂ (10–90 % band) and median score, A and B."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True, constrained_layout=True)
    reaches = np.arange(1, iterations + 1)
    for col, name in enumerate(("A", "B")):
        subject = SUBJECTS[name]
        patients = subject_group(name, seeds=seeds, seed=seed).patients
        for personalizer in registry.TUNINGS:
            traj = sessions(patients(noise_scale), personalizer, iterations)
            (line,) = axes[1, col].plot(
                reaches, np.median(traj.theta_hat, axis=1), label=f"{personalizer}: median θ̂"
            )
            axes[1, col].fill_between(
                reaches,
                *np.percentile(traj.theta_hat, [10, 90], axis=1),
                color=line.get_color(),
                alpha=0.15,
            )
            axes[0, col].plot(
                reaches,
                np.median(traj.score, axis=1),
                color=line.get_color(),
                label=f"{personalizer}: median score",
            )
        axes[1, col].axhline(subject.theta_star, color="k", ls="--", lw=1, label="θ*")
        axes[0, col].axhline(
            subject.preference(subject.theta_star), color="k", ls="--", lw=1, label="u(θ*)"
        )
        axes[0, col].set_title(f"subject {name} — {seeds} sessions, noise × {noise_scale}")
        axes[1, col].set_xlabel("reach")
        axes[0, col].set_ylabel("score J")
        axes[1, col].set_ylabel("synergy θ̂ (band: 10–90 %)")
        axes[1, col].set_ylim(0.8, 2.4)
    axes[0, 0].legend(fontsize=8)
    axes[1, 0].legend(fontsize=8)
    fig.savefig(path, dpi=120)
