"""The codes an export uses: standard systems where a concept exists, ours otherwise.

docs/fhir.md lists every SynergyFit code with its meaning. Standard ones: UCUM for units,
LOINC for the report's document type, HL7's observation-category and event-status values.
"""

from fhir.resources.R4B.codeableconcept import CodeableConcept
from fhir.resources.R4B.quantity import Quantity

SYNERGYFIT = "https://synergyfit.example/fhir/CodeSystem/synergyfit"
"""SynergyFit's own concepts (docs/fhir.md). A placeholder host until the project has one."""
PERSONALIZER = "https://synergyfit.example/fhir/CodeSystem/personalizer"
"""Personalizer names (`personalizer.create(name)`), versioned by the SynergyFit release."""
UCUM = "http://unitsofmeasure.org"
LOINC = "http://loinc.org"
OBSERVATION_CATEGORY = "http://terminology.hl7.org/CodeSystem/observation-category"

CONCEPTS = {
    "synergy-fitting": "Fitting of a synergistic prosthetic elbow",
    "synergistic-prosthetic-elbow": "Synergistic prosthetic elbow",
    "synergy-theta": "Personalized synergy θ (elbow velocity / shoulder velocity)",
    "theta-sd": "Standard deviation of the personalized θ",
    "theta-lower-95": "Lower bound of the 95 % interval of the personalized θ",
    "theta-upper-95": "Upper bound of the 95 % interval of the personalized θ",
    "score-mean-first-10": "Mean reach score over the first 10 scored reaches",
    "score-mean-last-10": "Mean reach score over the last 10 scored reaches",
    "scored-reaches": "Scored reaches in the session",
    "discarded-reaches": "Discarded reaches in the session (over 3 s, or judged invalid)",
    "forearm-length": "Prosthesis length, elbow to hand centre",
    "side": "Side of the residual limb",
    "converged": "θ̂ converged within the session",
    "not-converged": "θ̂ did not converge within the session",
    "not-found": "No personalized θ could be found",
}


def concept(code: str) -> CodeableConcept:
    """A SynergyFit concept, coded and with its text."""
    display = CONCEPTS[code]
    return CodeableConcept(
        coding=[{"system": SYNERGYFIT, "code": code, "display": display}], text=display
    )


def procedure_category() -> list[CodeableConcept]:
    """Observations made during a procedure (HL7 observation-category)."""
    coding = {"system": OBSERVATION_CATEGORY, "code": "procedure", "display": "Procedure"}
    return [CodeableConcept(coding=[coding])]


PROCEDURE_NOTE = CodeableConcept(
    coding=[{"system": LOINC, "code": "28570-0", "display": "Procedure note"}],
    text="SynergyFit session report",
)


def dimensionless(value: float) -> Quantity:
    """θ is a ratio of velocities: UCUM's unity."""
    return Quantity(value=value, unit="1", system=UCUM, code="1")


def score(value: float) -> Quantity:
    """The paper's reach score J, 0–200.02 (a UCUM annotation: no physical unit)."""
    return Quantity(value=value, unit="score", system=UCUM, code="{score}")


def centimetres(value: float) -> Quantity:
    return Quantity(value=value, unit="cm", system=UCUM, code="cm")
