"""What every personalizer shares: settings common to all, the safe θ, and the thin class.

An algorithm is a pure step ``step(settings, state, scores) -> (state, output)`` over arrays
whose leading axis is subjects (see `signals`). `Personalizer` wraps one subject of it behind
the small stable API of docs/personalizer.md; the state it holds is explicit and
JSON-serialisable, so a session survives a restart as one stored row.
"""

import dataclasses
import functools
import math
import numbers
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, Self

import numpy as np

from personalizer import signals, task

MODES = ("init", "gradient", "newton", "explore", "exploit")
"""Optimizer modes, in the order of their integer codes in `StepOutput.mode`.

``init``, ``gradient`` and ``newton`` are the extremum seekers' (paper IV-C); ``explore``
(heading for a θ chosen to learn, away from θ̂) and ``exploit`` (heading for θ̂) are those of
the model-based personalizers (`bayes_quadratic`, `bayesopt`, `oracle`).
"""


RANGE_FIELDS = ("theta_min", "theta_max", "max_step")
"""The settings a session's safe range sets (`task.SafeRange`), never a tuning's own choice."""


def range_settings(settings_type: type, safe: task.SafeRange) -> dict[str, float]:
    """The settings of `settings_type` that `safe` sets: its range, and its step where the
    personalizer limits its own step (the live path limits every step to it as well)."""
    names = {f.name for f in dataclasses.fields(settings_type)}
    return {name: getattr(safe, name) for name in RANGE_FIELDS if name in names}


Bounds = Mapping[str, tuple[float, float]]
"""Each setting's inclusive [low, high] (every entry of a list setting; None is not bounded)."""

THETA_BOUNDS = (task.THETA_HARD_MIN, task.THETA_HARD_MAX)
"""Where a tuning's θ range may lie: within the hard limits."""


def setting_bounds(settings_type: type) -> Bounds:
    """Every setting's bounds: each class's ``BOUNDS``, a subclass's overriding its bases'."""
    merged: dict[str, tuple[float, float]] = {}
    for cls in reversed(settings_type.__mro__):
        merged.update(vars(cls).get("BOUNDS", {}))
    return merged


@functools.cache
def _annotations(settings_type: type) -> dict[str, Any]:
    return typing.get_type_hints(settings_type)


def _is_number(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _conforms(value: object, annotation: Any) -> bool:
    """Whether `value` has the JSON type `annotation` names: a bool is not a number, and an
    integer setting refuses 1.0."""
    args = typing.get_args(annotation)
    if isinstance(annotation, types.UnionType) or typing.get_origin(annotation) is typing.Union:
        return any(_conforms(value, a) for a in args)
    if typing.get_origin(annotation) is tuple:
        if not isinstance(value, tuple):
            return False
        entries = args[:1] * len(value) if args[-1] is Ellipsis else args
        return len(entries) == len(value) and all(map(_conforms, value, entries))
    if annotation is type(None):
        return value is None
    if annotation is int:
        return isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if annotation is float:
        return _is_number(value)
    return isinstance(value, annotation)


def takes_numbers(annotation: Any) -> bool:
    """Whether a setting of this type holds numbers (and so has bounds)."""
    return annotation in (int, float) or any(map(takes_numbers, typing.get_args(annotation)))


def _type_words(annotation: Any) -> str:
    args = typing.get_args(annotation)
    if isinstance(annotation, types.UnionType):
        return " or ".join(_type_words(a) for a in args)
    if typing.get_origin(annotation) is tuple:
        return "a list of numbers"
    words = {int: "an integer", float: "a number", bool: "true or false", type(None): "null"}
    return words.get(annotation, annotation.__name__)


def check_settings(settings: object) -> None:
    """Every setting of the right JSON type and within its class's bounds (`setting_bounds`),
    so that the personalizer is well defined for any settings it accepts; ValueError if not.
    A settings class that leaves a field without bounds fails here on its defaults."""
    hints, bounds = _annotations(type(settings)), setting_bounds(type(settings))
    for field in dataclasses.fields(settings):  # type: ignore[arg-type]
        name, value = field.name, getattr(settings, field.name)
        if not _conforms(value, hints[name]):
            raise ValueError(f"{name} must be {_type_words(hints[name])}, got {value!r}")
        if name not in bounds:
            if takes_numbers(hints[name]):
                raise TypeError(f"{type(settings).__name__}.{name} has no bounds")
            continue
        low, high = bounds[name]
        entries = value if isinstance(value, tuple) else (value,)
        if any(_is_number(v) and not low <= v <= high for v in entries):
            raise ValueError(f"{name} must lie within [{low:g}, {high:g}], got {value!r}")


@dataclasses.dataclass(frozen=True)
class Settings:
    """Settings every dither-based personalizer has (paper IV-D, V-A)."""

    BOUNDS: ClassVar[Bounds] = {
        "dither_amplitude": (0.001, 0.25),
        "omega_o": (0.05, math.pi / 2),
        "optimizer_gain": (0.0, 10.0),
        "init_iterations": (0, 1000),
        "theta_0": THETA_BOUNDS,
        "theta_min": THETA_BOUNDS,
        "theta_max": THETA_BOUNDS,
    }

    dither_amplitude: float = 0.02
    """a, in θ units: amplitude of the sinusoidal dither (subjects accept a ≤ 0.05)."""
    omega_o: float = math.pi / 4
    """ω_o, rad/iteration: dither frequency (π/4 = one period every 8 reaches)."""
    optimizer_gain: float = 0.05
    """k, dimensionless: optimizer gain."""
    init_iterations: int = 8
    """Reaches that only initialise filter and observer; θ̂ is held (one dither period)."""
    theta_0: float = task.THETA_0
    """θ̂ at the first reach."""
    theta_min: float = task.THETA_MIN
    """Lowest θ ever applied."""
    theta_max: float = task.THETA_MAX
    """Highest θ ever applied."""

    def __post_init__(self) -> None:
        check_settings(self)
        if not self.theta_min + 2 * self.dither_amplitude < self.theta_max:
            raise ValueError("the dither must fit inside [theta_min, theta_max]")
        if not self.theta_min <= self.theta_0 <= self.theta_max:
            raise ValueError(f"theta_0 {self.theta_0} is outside the safe range")
        if self.dither_amplitude <= 0 or self.omega_o <= 0 or self.optimizer_gain <= 0:
            raise ValueError("dither_amplitude, omega_o and optimizer_gain must be > 0")


@dataclasses.dataclass(frozen=True)
class Limits:
    """Settings every personalizer without a dither has: where it starts and the safe range."""

    BOUNDS: ClassVar[Bounds] = {
        "theta_0": THETA_BOUNDS,
        "theta_min": THETA_BOUNDS,
        "theta_max": THETA_BOUNDS,
    }

    theta_0: float = task.THETA_0
    """θ of the first reach."""
    theta_min: float = task.THETA_MIN
    """Lowest θ ever applied."""
    theta_max: float = task.THETA_MAX
    """Highest θ ever applied."""

    def __post_init__(self) -> None:
        check_settings(self)
        if not self.theta_min < self.theta_max:
            raise ValueError("theta_min must be below theta_max")
        if not self.theta_min <= self.theta_0 <= self.theta_max:
            raise ValueError(f"theta_0 {self.theta_0} is outside the safe range")


def limit_step(theta: np.ndarray, desired: np.ndarray, max_step: float | None) -> np.ndarray:
    """`desired`, moved no further than `max_step` from `theta` (None: anywhere)."""
    if max_step is None:
        return desired
    return np.clip(desired, theta - max_step, theta + max_step)


def clip_theta_hat(settings: Settings, theta_hat: np.ndarray) -> np.ndarray:
    """θ̂ kept where θ̂ ± a is safe, so the dither is never cut and θ̂ never winds up."""
    a = settings.dither_amplitude
    return np.clip(theta_hat, settings.theta_min + a, settings.theta_max - a)


def advance(settings: Settings, theta_hat: np.ndarray, change: np.ndarray) -> np.ndarray:
    """θ̂ + change, kept in bounds; a NaN change (overflowed estimates) moves nothing."""
    with np.errstate(invalid="ignore"):
        return clip_theta_hat(settings, theta_hat + np.nan_to_num(change, nan=0.0))


def applied_theta(settings: Settings, theta_hat: np.ndarray, iteration: int) -> np.ndarray:
    """θ_i = θ̂_i + a·sin(ω_o i), clipped once more so rounding can never leave the range."""
    theta = theta_hat + signals.dither(settings.dither_amplitude, settings.omega_o, iteration)
    return np.clip(theta, settings.theta_min, settings.theta_max)


@dataclasses.dataclass(frozen=True)
class StepOutput:
    """What one step produced, per subject: the next θ and the parts of the update."""

    theta: np.ndarray
    """θ to apply on the next reach (dither included)."""
    theta_hat: np.ndarray
    """θ̂ after the update: the current estimate of the subject's best synergy."""
    filtered_score: np.ndarray
    gradient: np.ndarray
    """Estimated dJ/dθ, score per θ unit."""
    curvature: np.ndarray
    """Estimated d²J/dθ², score per θ unit²; NaN where the algorithm has none."""
    mode: np.ndarray
    """Index into `MODES`."""
    uncertainty: np.ndarray | None = None
    """Standard deviation of the estimate θ̂, θ units; None (or NaN) where there is none."""


@dataclasses.dataclass(frozen=True)
class StepResult:
    """`StepOutput` of one subject, as plain Python values (what a dashboard shows)."""

    theta: float
    theta_hat: float
    filtered_score: float
    gradient: float
    curvature: float | None
    mode: str
    uncertainty: float | None = None
    """Standard deviation of θ̂ in θ units (None: the algorithm does not estimate one)."""


def _optional(values: np.ndarray | None) -> float | None:
    """Element 0 as a float, or None where it is absent or NaN."""
    if values is None:
        return None
    value = float(values[0])
    return None if math.isnan(value) else value


@dataclasses.dataclass(frozen=True)
class Prior:
    """What an earlier, accepted session knows of this patient's best synergy θ*.

    A Gaussian belief, θ* ~ N(theta, sd²). A personalizer always starts there (θ_0 = theta);
    one whose `uses_prior` is true also starts from that belief instead of the whole range, so
    a new session confirms or refines a known θ rather than re-exploring.
    """

    theta: float
    sd: float

    def __post_init__(self) -> None:
        hard = task.THETA_HARD_MIN, task.THETA_HARD_MAX
        if not (math.isfinite(self.theta) and hard[0] <= self.theta <= hard[1]):
            raise ValueError(f"prior theta {self.theta} is outside the safe range")
        if not (math.isfinite(self.sd) and self.sd > 0):
            raise ValueError(f"prior sd must be a positive number, got {self.sd}")


def check_scores(scores: np.ndarray) -> None:
    if not np.all(np.isfinite(scores)):
        raise ValueError(f"a score must be a finite number, got {scores!r}")


class Personalizer:
    """One subject's personalizer: the stable API (docs/personalizer.md) over a pure batched step.

    Subclasses name their `kind`, their settings and state types and their `step`.
    """

    kind: ClassVar[str]
    uses_prior: ClassVar[bool] = False
    """Whether a `Prior` shapes the initial belief; False: it only sets where θ starts."""
    settings_type: ClassVar[type[Settings] | type[Limits]]
    state_type: ClassVar[type]
    step: ClassVar[Callable[..., tuple[Any, StepOutput]]]
    initial_state: ClassVar[Callable[[Any, int], Any]]

    @staticmethod
    def next_theta(settings: Any, state: Any) -> np.ndarray:
        """θ each subject applies on its next reach, from a state: θ̂ + dither, in bounds.

        Algorithms whose applied θ is not θ̂ + dither keep it in their state and override this.
        """
        return applied_theta(settings, state.theta_hat, state.iteration)

    @staticmethod
    def with_prior(settings: Any, state: Any, prior: Prior) -> Any:
        """The initial `state` reshaped by `prior`; only algorithms with `uses_prior` override."""
        return state

    @staticmethod
    def measured_at(settings: Any, state: Any, theta: np.ndarray) -> Any:
        """`state` told that the next reach is made at `theta` instead of its own θ (a clinician
        holds θ). Algorithms that fit the scores against θ override this; the extremum seekers
        learn only from their own dither, so for them a held reach passes through their
        filters unchanged (with no dither their gradient estimate decays rather than moves)."""
        return state

    def __init__(
        self,
        settings: Settings | Limits | None = None,
        *,
        prior: Prior | None = None,
        **overrides: Any,
    ) -> None:
        base = settings if settings is not None else self.settings_type()
        # JSON has no tuples: a list-valued override (observer_gain, say) is one
        overrides = {k: tuple(v) if isinstance(v, list) else v for k, v in overrides.items()}
        if prior is not None:
            overrides.setdefault("theta_0", prior.theta)
        self.settings = dataclasses.replace(base, **overrides)
        self._state = type(self).initial_state(self.settings, 1)
        if prior is not None:
            self._state = type(self).with_prior(self.settings, self._state, prior)
        self.last: StepResult | None = None
        """The parts of the last update, or None before the first."""

    @property
    def theta(self) -> float:
        """The synergy to apply on the next reach: dither included, always in bounds."""
        return float(type(self).next_theta(self.settings, self._state)[0])

    @property
    def theta_hat(self) -> float:
        """The current estimate of the patient's best synergy."""
        return float(self._state.theta_hat[0])

    @property
    def iteration(self) -> int:
        """The index of the next reach, from 1."""
        return self._state.iteration

    def update(self, score: float, theta: float | None = None) -> float:
        """Take the score of the reach just made at `theta` (default: `self.theta`, the one
        this personalizer asked for; another when a clinician held θ); return the next θ.

        Raises `ValueError` for a score or θ that is not a finite number, or a θ outside the
        safe range; the state is then as it was.
        """
        if isinstance(score, bool) or not isinstance(score, numbers.Real):
            raise ValueError(f"a score must be a finite number, got {score!r}")
        scores = np.array([score], dtype=float)
        check_scores(scores)
        state = self._state
        if theta is not None:
            if not (
                math.isfinite(theta) and self.settings.theta_min <= theta <= self.settings.theta_max
            ):
                raise ValueError(f"theta {theta!r} is outside the safe range")
            state = type(self).measured_at(self.settings, state, np.array([float(theta)]))
        self._state, out = type(self).step(self.settings, state, scores)
        self.last = StepResult(
            theta=float(out.theta[0]),
            theta_hat=float(out.theta_hat[0]),
            filtered_score=float(out.filtered_score[0]),
            gradient=float(out.gradient[0]),
            curvature=_optional(out.curvature),
            mode=MODES[int(out.mode[0])],
            uncertainty=_optional(out.uncertainty),
        )
        return self.last.theta

    @property
    def state(self) -> dict[str, Any]:
        """A JSON-serialisable snapshot; `from_state` resumes it bit-identically."""
        return {
            "kind": self.kind,
            "settings": dataclasses.asdict(self.settings),
            **self.changing_state,
        }

    @property
    def changing_state(self) -> dict[str, Any]:
        """`state` without kind and settings: what changes from one reach to the next (what
        a caller that keeps kind and settings itself stores per reach)."""
        fields = {f.name: getattr(self._state, f.name) for f in dataclasses.fields(self._state)}
        return {k: v if isinstance(v, int) else v[0].tolist() for k, v in fields.items()}

    @classmethod
    def settings_of(cls, state: dict[str, Any]) -> Any:
        """The settings `state` was taken with (ValueError: another kind's state, or settings
        out of their bounds)."""
        if state.get("kind") != cls.kind:
            raise ValueError(f"a {state.get('kind')!r} state cannot resume a {cls.kind!r}")
        return cls.settings_type(
            **{k: tuple(v) if isinstance(v, list) else v for k, v in state["settings"].items()}
        )

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> Self:
        """The personalizer exactly as it was when `state` was taken."""
        settings = cls.settings_of(state)
        # Not through __init__: its settings checked again and a first state made, only to
        # be replaced (a third of a resumed reach's CPU for the Bayesian personalizers).
        p = cls.__new__(cls)
        p.settings, p.last = settings, None
        values = {f.name: state[f.name] for f in dataclasses.fields(cls.state_type)}
        p._state = cls.state_type(
            **{k: v if isinstance(v, int) else np.array([v]) for k, v in values.items()}
        )
        return p
