"""Sessions the personalizer tests build by hand: the study's controller written as a plain
loop of its equations (what `paper-as-run` is checked against), and a recorded session as CSV
text (what `synergyfit analyse` reads)."""

import math

import numpy as np

GAIN = np.array([0.3840, 0.6067, -0.2273, -0.8977, -1.0302])


def rotation(angle: float) -> list[list[float]]:
    return [[math.cos(angle), math.sin(angle)], [-math.sin(angle), math.cos(angle)]]


def plain_observer_matrices() -> tuple[np.ndarray, np.ndarray]:
    """exp(Φ_o): the oscillator pairs turned by 1 and 2 rad a step; Ψ_o."""
    r = np.zeros((5, 5))
    r[0, 0] = 1.0
    r[1:3, 1:3] = rotation(1.0)
    r[3:5, 3:5] = rotation(2.0)
    return r, np.array([1.0, 1.0, 0.0, 0.0, -0.25])


def plain_band_pass() -> tuple[list[float], list[float]]:
    """(ω_c/Q)s / (s² + (ω_c/Q)s + ω_c²) with s = 2(z − 1)/(z + 1), by hand."""
    wc, q = math.sqrt(2) * math.pi / 4, 5.0
    bw = wc / q
    d = 4 + 2 * bw + wc**2
    return [2 * bw / d, 0.0, -2 * bw / d], [1.0, (2 * wc**2 - 8) / d, (4 - 2 * bw + wc**2) / d]


def plain_session(
    reaches: int = 150,
    seed: int = 7,
    theta_star: float = 1.9,
    delay: bool = True,
    integrated: bool = True,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A closed-loop session of the study's controller on a noisy quadratic cost, written as a
    plain loop of its equations: (θ of each reach, its score = −cost, the gradient of dJ/dθ)."""
    rng = np.random.default_rng(seed)
    a, w, k, eps, lo, hi = 0.06, math.pi / 4, -0.0008, 0.1, 0.8, 2.6
    (b0, b1, b2), (_, a1, a2) = plain_band_pass()
    r, psi = plain_observer_matrices()
    x, z = 1.0, np.zeros(5)
    j1 = j2 = y1 = y2 = 0.0
    thetas, scores, gradients = [], [], []
    for t in range(1, reaches + 1):
        theta = x if integrated else x + a * math.sin(w * (t - 1))
        theta = min(max(theta, lo), hi)
        cost = 20 + 100 * (theta - theta_star) ** 2 + rng.normal(0, 0.5)
        thetas.append(theta)
        scores.append(-cost)
        y = b0 * cost + b1 * j1 + b2 * j2 - a1 * y1 - a2 * y2
        u = y1 if delay else y
        j2, j1, y2, y1 = j1, cost, y1, y
        z = w * (r @ z + GAIN * (u - psi @ z))
        g = (math.sin(w * t) * z[1] + math.cos(w * t) * z[2]) / a
        h = (math.sin(2 * w * t) * z[3] + math.cos(2 * w * t) * z[4]) / a**2
        gradients.append(g)
        if abs(g) < -eps * h:
            x -= k * w * g / h
        else:
            x += k * w * g
        if integrated:
            x += a * math.sin(w * t)
    return np.array(thetas), np.array(scores), np.array(gradients)


def sweep_csv(theta_star: float = 1.6, reaches: int = 80, seed: int = 3) -> str:
    """A session that walks θ up from 1.0 past θ*, scored on a concave map with noise."""
    rng = np.random.default_rng(seed)
    theta = np.round(np.linspace(1.0, 2.2, reaches), 3)
    score = 100 - 60 * (theta - theta_star) ** 2 + rng.normal(0, 2, reaches)
    return "theta,score\n" + "".join(f"{t},{s:.3f}\n" for t, s in zip(theta, score, strict=True))
