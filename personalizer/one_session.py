"""One session's personalizer, the fastest way: the scalar update where an algorithm has one.

The live path steps one session per reach; the batched algorithms (`step` over arrays of
subjects) stay what benchmarks and simulations run. Both read and write the same stored
state, so which one a reach used changes nothing but its cost.
"""

from typing import Any

from personalizer import base, registry
from personalizer.bayes_evidence_scalar import (
    ScalarBayesEvidence,
    ScalarBayesEvidenceLocal,
    ScalarBayesLearningFit,
)
from personalizer.bayes_quadratic_scalar import ScalarBayesQuadratic

SCALAR: dict[str, Any] = {
    one.kind: one
    for one in (
        ScalarBayesQuadratic,
        ScalarBayesEvidence,
        ScalarBayesEvidenceLocal,
        ScalarBayesLearningFit,
    )
}
"""Algorithms (by kind) with a scalar update for one session."""


def resumed(tuning: str, settings: dict[str, Any], state: dict[str, Any]) -> base.Personalizer:
    """The personalizer of a session, from its tuning's name, settings and stored state."""
    algorithm, _ = registry.TUNINGS[tuning]
    one = SCALAR.get(algorithm.kind, algorithm)
    return one.from_state({"kind": algorithm.kind, "settings": settings, **state})
