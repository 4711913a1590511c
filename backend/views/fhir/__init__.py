"""FHIR R4 export (R4B models of `fhir.resources`): a patient's record or one session's as a
Bundle. `record` gathers what is exported, `resources` builds each resource, `bundle` puts
them together; docs/fhir.md is the mapping.
"""
