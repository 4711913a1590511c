"""Simulated patients: the grey-box model of motor preference and adaptation (paper III).

For a person with parameters (λ, Φ, Γ, Ψ, σ), at reach i with synergy θ_i::

    u_i     = λ·[θ_i², θ_i, 1]              motor preference: a concave quadratic, θ* = −λ1/(2λ0)
    J_i     = Ψ x_i + σ·v_i,  v_i ~ N(0, 1)  the score of reach i
    x_{i+1} = Φ x_i + Γ u_i                  motor adaptation, unity steady-state gain

This is the paper's indexing, kept on purpose: the score of reach i reflects the synergies of
the reaches before it (relative degree one, the paper's Condition 2). It is what makes the
black-box ES fail on subject B (a 106° lag at ω_o = π/4). A person arrives practised: at the
first reach x is the steady state of u(θ_1) (the paper gives 5 practice reaches).

`GreyBoxPatient` steps many people at once (one array element each), so a population is
simulated without a Python loop per person; a single patient is a population of one.
"""

import dataclasses
from collections.abc import Sequence
from typing import Any, Self

import numpy as np


@dataclasses.dataclass(frozen=True)
class Subject:
    """One simulated person's grey-box parameters."""

    lam: tuple[float, float, float]
    """λ, score units: u(θ) = λ0 θ² + λ1 θ + λ2, with λ0 < 0."""
    phi: tuple[tuple[float, float], tuple[float, float]]
    """Φ: adaptation state matrix (stable)."""
    gamma: tuple[float, float]
    """Γ: input vector; Γ[0] < 0 gives an undershoot after a change of θ."""
    psi: tuple[float, float] = (1.0, 0.0)
    """Ψ: output vector."""
    sigma: float = 0.0
    """σ, score units: standard deviation of the reach-to-reach variation v."""

    @property
    def theta_star(self) -> float:
        """The person's best synergy, θ* = −λ1 / (2 λ0)."""
        return -self.lam[1] / (2 * self.lam[0])

    def preference(self, theta: np.ndarray | float) -> np.ndarray | float:
        """u(θ): the steady-state score at synergy θ."""
        l0, l1, l2 = self.lam
        return (l0 * theta + l1) * theta + l2

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Self:
        """A subject from `dataclasses.asdict` output (lists accepted for tuples)."""
        return cls(
            lam=tuple(d["lam"]),
            phi=tuple(tuple(row) for row in d["phi"]),
            gamma=tuple(d["gamma"]),
            psi=tuple(d.get("psi", (1.0, 0.0))),
            sigma=float(d.get("sigma", 0.0)),
        )


SUBJECTS = {
    "A": Subject(
        lam=(-158.15, 529.18, -293.34),
        phi=((0, 1), (0.068, 0.35)),
        gamma=(0.839, 0.037),
        sigma=16.81,
    ),
    "B": Subject(
        lam=(-96.18, 342.13, -147.86),
        phi=((0, 1), (-0.017, 0.25)),
        gamma=(-0.091, 0.834),
        sigma=22.36,
    ),
}
"""The two subjects identified in the paper (eq. 9-11, Table II)."""


def population(n: int, seed: int) -> list[Subject]:
    """`n` random people, reproducible from `seed`. The distributions (A and B lie inside):

    - θ* ~ U(1.1, 2.1): an interior optimum, at least 0.3 from the safe bounds;
    - peak score u(θ*) ~ U(100, 170), curvature −2λ0 with λ0 ~ −LogU(60, 250);
    - adaptation Φ = [[0, 1], [−p1 p2, p1 + p2]], Ψ = [1, 0]: with probability ½ two real
      poles p1 ~ U(0, 0.7), p2 ~ U(−0.2, 0.3), else a complex pair of modulus U(0.1, 0.5)
      and angle U(0, π/3);
    - Γ[0] (the share of a change of u seen at once, one reach later): with probability ½
      an undershoot U(−0.3, 0), else U(0.3, 0.95); Γ[1] then sets the steady-state gain to 1;
    - σ ~ U(10, 25) score units.
    """
    rng = np.random.default_rng(seed)
    theta_star = rng.uniform(1.1, 2.1, n)
    peak = rng.uniform(100, 170, n)
    lam0 = -np.exp(rng.uniform(np.log(60), np.log(250), n))
    real = rng.random(n) < 0.5
    p1 = np.where(real, rng.uniform(0, 0.7, n), 0)
    p2 = np.where(real, rng.uniform(-0.2, 0.3, n), 0)
    modulus, angle = rng.uniform(0.1, 0.5, n), rng.uniform(0, np.pi / 3, n)
    trace = np.where(real, p1 + p2, 2 * modulus * np.cos(angle))
    det = np.where(real, p1 * p2, modulus**2)
    undershoot = rng.random(n) < 0.5
    g0 = np.where(undershoot, rng.uniform(-0.3, 0, n), rng.uniform(0.3, 0.95, n))
    g1 = det + (1 - trace) * (1 - g0)
    sigma = rng.uniform(10, 25, n)
    return [
        Subject(
            lam=(lam0[k], -2 * lam0[k] * theta_star[k], peak[k] + lam0[k] * theta_star[k] ** 2),
            phi=((0.0, 1.0), (-det[k], trace[k])),
            gamma=(g0[k], g1[k]),
            sigma=sigma[k],
        )
        for k in range(n)
    ]


class GreyBoxPatient:
    """One or many simulated people doing reaches (see the module doc).

    `reach(theta)` takes θ for every person (a float for one) and returns their scores.
    `noise_scale` multiplies every σ (0: noise-free). `state` / `from_state` resume exactly.
    """

    def __init__(
        self,
        subjects: Subject | Sequence[Subject],
        seed: int | None = None,
        noise_scale: float = 1.0,
    ) -> None:
        self.single = isinstance(subjects, Subject)
        self.subjects = (subjects,) if self.single else tuple(subjects)
        self.noise_scale = noise_scale
        self.seed = seed
        self._rng = np.random.default_rng(seed)
        self._x: np.ndarray | None = None
        self._lam = np.array([s.lam for s in self.subjects], dtype=float)
        self._phi = np.array([s.phi for s in self.subjects], dtype=float)
        self._gamma = np.array([s.gamma for s in self.subjects], dtype=float)
        self._psi = np.array([s.psi for s in self.subjects], dtype=float)
        self._sigma = np.array([s.sigma for s in self.subjects], dtype=float) * noise_scale

    def preference(self, theta: np.ndarray) -> np.ndarray:
        """u(θ) for every person."""
        return (self._lam[:, 0] * theta + self._lam[:, 1]) * theta + self._lam[:, 2]

    @property
    def theta_star(self) -> np.ndarray:
        return -self._lam[:, 1] / (2 * self._lam[:, 0])

    def _steady_state(self, u: np.ndarray) -> np.ndarray:
        """x with x = Φx + Γu, per person (2×2 solve written out: elementwise, batch-exact)."""
        (p00, p01), (p10, p11) = np.moveaxis(self._phi, 0, -1)
        m00, m01, m10, m11 = 1 - p00, -p01, -p10, 1 - p11
        det = m00 * m11 - m01 * m10
        g0, g1 = self._gamma[:, 0] * u, self._gamma[:, 1] * u
        return np.stack([(m11 * g0 - m01 * g1) / det, (m00 * g1 - m10 * g0) / det], axis=1)

    def reach(self, theta: np.ndarray | float) -> np.ndarray | float:
        """Every person reaches once at their θ; returns the scores J."""
        theta = np.broadcast_to(np.asarray(theta, dtype=float), (len(self.subjects),))
        u = self.preference(theta)
        if self._x is None:
            self._x = self._steady_state(u)
        x = self._x
        score = self._psi[:, 0] * x[:, 0] + self._psi[:, 1] * x[:, 1] + self._noise()
        phi = self._phi
        self._x = np.stack(
            [
                phi[:, 0, 0] * x[:, 0] + phi[:, 0, 1] * x[:, 1] + self._gamma[:, 0] * u,
                phi[:, 1, 0] * x[:, 0] + phi[:, 1, 1] * x[:, 1] + self._gamma[:, 1] * u,
            ],
            axis=1,
        )
        return float(score[0]) if self.single else score

    def _noise(self) -> np.ndarray:
        """σ·v, this reach's variation for every person."""
        return self._sigma * self._rng.standard_normal(len(self.subjects))

    @property
    def state(self) -> dict[str, Any]:
        """A JSON-serialisable snapshot: parameters, adaptation state and noise generator."""
        return {
            "kind": "grey-box-patient",
            "subjects": [dataclasses.asdict(s) for s in self.subjects],
            "single": self.single,
            "seed": self.seed,
            "noise_scale": self.noise_scale,
            "x": None if self._x is None else self._x.tolist(),
            "rng": self._rng.bit_generator.state,
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> Self:
        subjects = [Subject.from_dict(d) for d in state["subjects"]]
        patient = cls(
            subjects[0] if state["single"] else subjects, state["seed"], state["noise_scale"]
        )
        patient._x = None if state["x"] is None else np.array(state["x"], dtype=float)
        patient._rng.bit_generator.state = state["rng"]
        return patient
