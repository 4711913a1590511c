"""Schemathesis over the whole OpenAPI of a real `synergyfit serve` (issue 14), anonymous and
signed in as an admin, with its response checks on: no 5xx, every status code and content
type documented, every body matching its documented schema.

`MAX_EXAMPLES` generated requests per operation and phase (examples, then fuzzing), seeded:
the number of cases each run made is asserted, so a change that silently stops the fuzzing
fails here. Longer runs: the same command without the limits (`schemathesis run --help`).
"""

import re
import subprocess
import sys
from pathlib import Path

SCHEMATHESIS = Path(sys.executable).with_name("schemathesis")
CHECKS = ",".join(
    (
        "not_a_server_error",
        "status_code_conformance",
        "content_type_conformance",
        "response_schema_conformance",
    )
)
MAX_EXAMPLES = 8
OPERATIONS = 47


def fuzz(url: str, cwd: Path, *headers: str) -> int:
    """One schemathesis run (its cache in `cwd`, not the repository); the cases it made."""
    command = [str(SCHEMATHESIS), "run", f"{url}/openapi.json", *headers, "--checks", CHECKS]
    command += ["--phases", "examples,fuzzing", "--max-examples", str(MAX_EXAMPLES), "--seed", "14"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=cwd)
    assert done.returncode == 0, done.stdout[-6000:] + done.stderr[-2000:]
    assert f"Tested: {OPERATIONS}" in done.stdout
    return int(re.search(r"(\d+) generated", done.stdout)[1])


def test_schemathesis_finds_no_failure_anonymous_or_signed_in(live_server, tmp_path):
    clinic = live_server.clinic()
    clinic.connected_session("FUZZ-1", 20)  # something real for the examples to find
    token = clinic.http.headers["Authorization"]
    anonymous = fuzz(live_server.url, tmp_path)
    signed_in = fuzz(live_server.url, tmp_path, "-H", f"Authorization: {token}")
    print(f"schemathesis: {anonymous} anonymous + {signed_in} signed-in cases")
    # Operations without parameters make one case each; the others make MAX_EXAMPLES.
    assert min(anonymous, signed_in) >= OPERATIONS * MAX_EXAMPLES // 2
