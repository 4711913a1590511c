"""Child process of the crash test: records iterations as fast as it can, forever (bounded).

Usage: python crash_writer.py DATABASE_URL SESSION_ID. Resumes at the session's next
iteration, and prints each index on its own line once `record_iteration` has returned (the
moment a device would be told). The parent kills it with SIGKILL at a random moment.
"""

import json
import sys
import time

import storage

TRAJECTORY = [[0.01 * k, 0.9 + 0.001 * k, 0.2 + 0.01 * k] for k in range(100)]  # a real size


def main(url: str, session_id: int) -> None:
    engine = storage.make_engine(url)
    with storage.make_sessionmaker(engine)() as db:
        index = storage.get_session(db, session_id).next_iteration
        recording = reach(session_id, index)  # warm: the first one imports the codec
        print("ready", flush=True)
        deadline = time.monotonic() + 30  # never outlive a parent that failed to kill us
        while time.monotonic() < deadline:
            storage.record_iteration(db, recording)
            print(index, flush=True)
            index += 1
            recording = reach(session_id, index)


def reach(session_id: int, index: int) -> storage.Recording:
    row = {
        "session_id": session_id,
        "index": index,
        "theta": 1.0 + index / 1000,
        "theta_hat": 1.0,
        "score": float(index),
        "trajectory": TRAJECTORY,
    }
    return storage.Recording(
        row,
        next_theta=1.0 + (index + 1) / 1000,
        personalizer_state=json.dumps({"kind": "crash-test", "step": index}),
        task_state=json.dumps({"step": index}),
    )


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]))
