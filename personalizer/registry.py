"""Personalizers by name, and resuming any of them from a stored state."""

from typing import Any

from personalizer import base
from personalizer.blackbox import BlackBoxPersonalizer, BlackBoxSettings
from personalizer.greybox import PAPER, GreyBoxPersonalizer, GreyBoxSettings

TUNINGS: dict[str, tuple[type[base.Personalizer], base.Settings]] = {
    "grey-box": (GreyBoxPersonalizer, GreyBoxSettings()),
    "paper": (GreyBoxPersonalizer, PAPER),
    "black-box": (BlackBoxPersonalizer, BlackBoxSettings()),
}
"""Each named personalizer: its algorithm and settings. `grey-box` is the product default."""

DEFAULT = "grey-box"


def create(name: str | None = None, **overrides: Any) -> base.Personalizer:
    """A new personalizer by name (None: the product's default), settings overridable."""
    name = DEFAULT if name is None else name
    if name not in TUNINGS:
        raise ValueError(f"unknown personalizer {name!r}; choose from {sorted(TUNINGS)}")
    algorithm, settings = TUNINGS[name]
    return algorithm(settings, **overrides)


def from_state(state: dict[str, Any]) -> base.Personalizer:
    """Any personalizer resumed from its `state` (dispatch on ``state["kind"]``)."""
    kinds = {cls.kind: cls for cls, _ in TUNINGS.values()}
    if state.get("kind") not in kinds:
        raise ValueError(f"unknown personalizer kind {state.get('kind')!r}")
    return kinds[state["kind"]].from_state(state)
