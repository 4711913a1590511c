"""CPU of one personalizer update on the live path, tunings side by side in one run.

    python scripts/measure_update_cpu.py bayes-evidence,bayes-quadratic [--people 10]
        [--scenario realistic]

Each tuning runs the same sessions (a scenario's tuning population, `stationary` unless
told, 150 reaches): every
reach resumes the session from its stored state through `one_session.resumed`, as the live
path does, and `time.process_time()` is read around `update()` alone. The tunings take turns
reach by reach, so a busy machine slows them alike. Prints the mean CPU per update, and the
slowest tenth's mean (an algorithm that does more on some reaches than on others); and,
apart, the mean CPU of `resumed` itself (what a reach costs more where the live path holds no
warm personalizer for the session and rebuilds it from the stored state).
"""

import argparse
import time

from personalizer import registry, scenarios
from personalizer.one_session import resumed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("tunings", help="comma list of tunings")
    parser.add_argument("--people", type=int, default=10)
    parser.add_argument("--reaches", type=int, default=150)
    parser.add_argument("--scenario", default="stationary", choices=sorted(scenarios.SCENARIOS))
    args = parser.parse_args()
    names = args.tunings.split(",")
    scenario = scenarios.SCENARIOS[args.scenario]
    patients = {n: scenario.patient(scenarios.TUNING, people=args.people, seeds=1) for n in names}
    stored = {}
    for name in names:
        fresh = registry.create(name)
        stored[name] = [(fresh.state["settings"], fresh.changing_state)] * args.people
    spent: dict[str, list[float]] = {name: [] for name in names}
    resuming = dict.fromkeys(names, 0.0)
    for _ in range(args.reaches):
        for name in names:
            start = time.process_time()
            sessions = [resumed(name, *kept) for kept in stored[name]]
            resuming[name] += time.process_time() - start
            scores = patients[name].reach([p.theta for p in sessions])
            for j, p in enumerate(sessions):
                start = time.process_time()
                p.update(float(scores[j]))
                spent[name].append(time.process_time() - start)
                stored[name][j] = (stored[name][j][0], p.changing_state)
    for name in names:
        times = sorted(spent[name])
        slowest = times[-max(len(times) // 10, 1) :]
        print(
            f"{name}: {sum(times) / len(times) * 1e3:.3f} ms of CPU an update "
            f"(the slowest tenth {sum(slowest) / len(slowest) * 1e3:.3f} ms; resumed "
            f"{resuming[name] / len(times) * 1e3:.3f} ms)"
        )


if __name__ == "__main__":
    main()
