"""SynergyFit's personalizer: on-line adaptation of a prosthetic elbow synergy θ.

Pure numerics (numpy, scipy); no web or database imports, so it drops into any VR loop::

    from personalizer import GreyBoxPersonalizer
    p = GreyBoxPersonalizer()
    theta = p.theta            # apply on the next reach
    p.update(score)            # that reach's score; returns the next θ
"""

from personalizer.base import MODES, Prior, StepResult
from personalizer.bayes_quadratic import BayesQuadraticPersonalizer, BayesQuadraticSettings
from personalizer.bayesopt import BayesOptPersonalizer, BayesOptSettings
from personalizer.blackbox import BlackBoxPersonalizer, BlackBoxSettings
from personalizer.greybox import PAPER, GreyBoxPersonalizer, GreyBoxSettings
from personalizer.paper_as_run import PaperAsRunPersonalizer, PaperAsRunSettings
from personalizer.patients import SUBJECTS, GreyBoxPatient, Subject, population
from personalizer.registry import TUNINGS, create, from_state
from personalizer.simulate import Trajectory, run, run_batch
from personalizer.task import THETA_0, THETA_MAX, THETA_MIN, score

__all__ = [
    "MODES",
    "PAPER",
    "SUBJECTS",
    "THETA_0",
    "THETA_MAX",
    "THETA_MIN",
    "TUNINGS",
    "BayesOptPersonalizer",
    "BayesOptSettings",
    "BayesQuadraticPersonalizer",
    "BayesQuadraticSettings",
    "BlackBoxPersonalizer",
    "BlackBoxSettings",
    "GreyBoxPatient",
    "GreyBoxPersonalizer",
    "GreyBoxSettings",
    "PaperAsRunPersonalizer",
    "PaperAsRunSettings",
    "Prior",
    "StepResult",
    "Subject",
    "Trajectory",
    "create",
    "from_state",
    "population",
    "run",
    "run_batch",
    "score",
]
