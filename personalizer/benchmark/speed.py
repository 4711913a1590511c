"""How fast a personalizer runs: vectorised over subjects against its scalar `update` loop."""

import time

from personalizer import registry
from personalizer.patients import GreyBoxPatient, population
from personalizer.simulate import run, run_batch


def measure_speed(
    name: str, *, subjects: int, iterations: int, sample: int = 50
) -> dict[str, float | str]:
    """Seconds for `subjects` × `iterations` of personalizer `name` vectorised vs. its scalar
    `update()` loop (timed on a `sample` of them, extrapolated), measured side by side."""
    people = population(subjects, seed=0)
    algorithm, settings = registry.TUNINGS[name]
    start = time.perf_counter()
    run_batch(GreyBoxPatient(people, seed=0), algorithm, settings, iterations)
    vectorised = time.perf_counter() - start
    start = time.perf_counter()
    for k, person in enumerate(people[:sample]):
        run(GreyBoxPatient(person, seed=k), algorithm(settings), iterations)
    scalar = (time.perf_counter() - start) * subjects / sample
    return {
        "personalizer": name,
        "speed_subjects": subjects,
        "iterations": iterations,
        "vectorised_s": vectorised,
        "scalar_extrapolated_s": scalar,
        "ratio": scalar / vectorised,
    }
