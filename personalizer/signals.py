"""Signal parts shared by the personalizers: the sinusoidal dither and a biquad filter.

Everything here runs on arrays whose leading axis is "subjects", so one call steps a whole
simulated population; a single session is a population of one. The arithmetic is elementwise
(no BLAS), so a subject's numbers do not depend on how many others share the batch.
"""

import math
from dataclasses import dataclass

import numpy as np


def dither(amplitude: float, omega_o: float, iteration: int) -> float:
    """The probing perturbation added to θ̂ at reach `iteration`: ``a·sin(ω_o·i)`` (paper IV-D)."""
    return amplitude * np.sin(omega_o * iteration)


def rotate(x: np.ndarray, y: np.ndarray, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """One step of a sampled oscillator: (x, y) = amp·(sin, cos)(φ) → amp·(sin, cos)(φ + angle)."""
    c, s = math.cos(angle), math.sin(angle)
    return c * x + s * y, c * y - s * x


@dataclass(frozen=True)
class Biquad:
    """A second-order IIR filter ``b(z)/a(z)`` stepped one sample at a time.

    The state is the two delay registers of the transposed direct form II, as in
    `scipy.signal.lfilter`'s ``zi``; it is passed in and returned, never kept here.
    """

    b: tuple[float, float, float]
    a: tuple[float, float, float]

    # scipy.signal is imported where a filter is designed, not at module import: it takes
    # about a second to import, which every `import personalizer` and CLI start would pay.

    @classmethod
    def bandpass(cls, centre: float, quality: float) -> "Biquad":
        """A resonant band-pass with unit gain at `centre` (rad/iteration), Q = `quality`."""
        from scipy import signal

        b, a = signal.iirpeak(centre, quality, fs=2 * np.pi)
        return cls(tuple(b / a[0]), tuple(a / a[0]))

    @classmethod
    def bilinear_bandpass(cls, centre: float, quality: float) -> "Biquad":
        """The analogue band-pass ``(ω_c/Q)s / (s² + (ω_c/Q)s + ω_c²)``, ω_c = `centre`
        (rad/iteration), Q = `quality`, discretised by the bilinear transform with T = 1 reach
        and no prewarping (so its peak sits a little below ω_c)."""
        from scipy import signal

        b, a = signal.bilinear([centre / quality, 0.0], [1.0, centre / quality, centre**2], fs=1)
        return cls(tuple(b / a[0]), tuple(a / a[0]))

    @classmethod
    def highpass(cls, corner: float) -> "Biquad":
        """A first-order Butterworth high-pass at `corner` (rad/iteration), as a biquad."""
        from scipy import signal

        b, a = signal.butter(1, corner, btype="highpass", fs=2 * np.pi)
        return cls((*b, 0.0), (*a, 0.0))

    def response(self, omega: float) -> complex:
        """The filter's complex frequency response at `omega` (rad/iteration)."""
        from scipy import signal

        _, h = signal.freqz(self.b, self.a, worN=[omega])
        return complex(h[0])

    def at_rest(self, x: np.ndarray) -> np.ndarray:
        """The state that makes a constant input `x` pass without a transient, shape (n, 2)."""
        from scipy import signal

        return np.multiply.outer(x, signal.lfilter_zi(self.b, self.a))

    def step(self, state: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """One sample through the filter: returns (new state (n, 2), output (n,))."""
        b0, b1, b2 = self.b
        _, a1, a2 = self.a
        y = b0 * x + state[:, 0]
        new_state = np.stack([b1 * x - a1 * y + state[:, 1], b2 * x - a2 * y], axis=1)
        return new_state, y
