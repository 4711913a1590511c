"""The live path's refusals, raised by `lifecycle` and turned into HTTP answers by
`backend.api.errors` (which needs only these classes, not the numerics behind them)."""


class InvalidSettings(ValueError):
    """The personalizer name or settings of a new session are not usable."""


class InvalidDecision(ValueError):
    """An accepted θ outside the range the session applied, or a result that cannot be accepted."""


class InvalidRange(ValueError):
    """A session's safe range or step outside the hard limits, or a θ outside the range."""


class NeedsOverride(ValueError):
    """Accepting a result whose verdict is not converged, without a reason to override it."""
