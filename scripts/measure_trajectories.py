"""What a device's trajectories cost: database bytes a reach, and the JSON export's size and time.

    PYTHONPATH=. python scripts/measure_trajectories.py --reaches 288 --kind dense

Runs the service in-process on a fresh SQLite file (in a temporary folder), starts one
connected session and sends `--reaches` reaches, each with a trajectory: ``dense`` is a
tracker's 2,000 samples (1 kHz) of all five series, a smooth reach with 0.1 mm and 1 mrad of
noise; ``kinematic`` is the simulated arm's own (90 Hz, `personalizer.kinematic`). Prints the
database's growth a reach (after a WAL checkpoint), the reach's median round trip, and the
JSON export's bytes, seconds and growth of the process's peak memory, with trajectories and
without (the client reads it as it comes).
"""

import argparse
import resource
import sqlite3
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from fastapi.testclient import TestClient

from backend.app import create_app
from backend.settings import Settings
from personalizer.kinematic import KinematicPatient

PASSWORD = "measure-trajectories-1"


def dense(rng: np.random.Generator, samples: int = 2000) -> dict:
    t = np.arange(samples) / 1000.0
    s = t / t[-1]
    progress = 10 * s**3 - 15 * s**4 + 6 * s**5  # minimum jerk
    noise = rng.normal(0.0, 1e-4, (samples, 3))
    hand = np.array([0.25, 1.05, 0.1]) + np.outer(progress, [0.05, 0.15, 0.35]) + noise
    shoulder_position = np.array([0.2, 1.4, 0.0]) + rng.normal(0.0, 1e-4, (samples, 3))
    return {
        "t": t.tolist(),
        "hand": hand.tolist(),
        "shoulder": (0.2 + 0.9 * progress + rng.normal(0.0, 1e-3, samples)).tolist(),
        "elbow": (1.6 - 1.2 * progress + rng.normal(0.0, 1e-3, samples)).tolist(),
        "shoulder_position": shoulder_position.tolist(),
    }


def database_bytes(path: Path) -> int:
    with sqlite3.connect(path) as db:
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
        pages = db.execute("PRAGMA page_count").fetchone()[0]
        free = db.execute("PRAGMA freelist_count").fetchone()[0]
        return (pages - free) * db.execute("PRAGMA page_size").fetchone()[0]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reaches", type=int, default=288)
    parser.add_argument("--kind", choices=("dense", "kinematic"), default="dense")
    args = parser.parse_args()
    rng = np.random.default_rng(7)
    person = KinematicPatient(seed=7)
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "synergyfit.db"
        settings = Settings(
            database_url=f"sqlite:///{path}",
            data_dir=Path(folder),
            admin_email="admin@clinic.example",
            admin_password=PASSWORD,
            secret_key="m" * 40,
        )
        with TestClient(create_app(settings)) as client:
            form = {"username": settings.admin_email, "password": PASSWORD}
            token = client.post("/api/auth/token", data=form).json()["access_token"]
            auth = {"Authorization": f"Bearer {token}"}
            patient = client.post("/api/patients", json={"code": "M-001"}, headers=auth).json()
            body = {"task": "connected", "iterations": args.reaches}
            url = f"/api/patients/{patient['id']}/sessions"
            session_id = client.post(url, json=body, headers=auth).json()["id"]
            client.post(f"/api/sessions/{session_id}/start", headers=auth)
            device_token = client.post(
                f"/api/sessions/{session_id}/device-token", headers=auth
            ).json()["token"]
            device = {"Authorization": f"Bearer {device_token}"}
            before = database_bytes(path)
            theta, round_trips, samples = 1.2, [], 0
            for index in range(1, args.reaches + 1):
                if args.kind == "dense":
                    trajectory = dense(rng)
                else:
                    trajectory = person.reach(theta, trajectory=True).trajectory
                samples += len(trajectory["t"])
                reach = {"iteration": index, "score": 120.0, "trajectory": trajectory}
                start = time.perf_counter()
                answer = client.post(
                    f"/api/sessions/{session_id}/reaches", json=reach, headers=device
                )
                round_trips.append(time.perf_counter() - start)
                assert answer.status_code == 200, answer.text
                theta = answer.json()["theta"]
            grown = database_bytes(path) - before
            each = samples / args.reaches
            print(f"{args.reaches} reaches ({args.kind}, {each:.0f} samples each)")
            print(f"database: {grown / args.reaches / 1000:.1f} kB a reach ({grown / 1e6:.1f} MB)")
            print(f"reach round trip: median {1000 * statistics.median(round_trips):.1f} ms")
            for query in ("?trajectories=true", ""):
                peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
                start = time.perf_counter()
                url = f"/api/sessions/{session_id}/export.json{query}"
                size = 0
                with client.stream("GET", url, headers=auth) as exported:
                    assert exported.status_code == 200
                    for chunk in exported.iter_bytes():
                        size += len(chunk)
                seconds = time.perf_counter() - start
                grew = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss - peak
                print(
                    f"export.json{query or ' (no trajectories)'}: {size / 1e6:.2f} MB in "
                    f"{seconds:.2f} s, the process's peak memory {grew / 1000:+.0f} MB"
                )


if __name__ == "__main__":
    main()
