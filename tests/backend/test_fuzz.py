"""Schemathesis over the whole OpenAPI of a real `synergyfit serve`, anonymous and signed in
as an admin (then also stateful: sequences of calls along the links it infers between
operations), with its response checks on: no 5xx, every status code and content type
documented, every body matching its documented schema.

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
OPERATIONS = 52
ENDS_SIGN_INS = ("/api/auth/sign-out", "/api/clinicians/{clinician_id}/password")
"""Operations that end the admin's own sign-in (signing out, resetting their own password):
fuzzed last, with a token of their own, so the other runs stay signed in."""


def fuzz(url: str, cwd: Path, *options: str, phases: str, tested: int) -> tuple[int, str]:
    """One schemathesis run (its cache in `cwd`, not the repository): the cases it made, and
    what it printed."""
    command = [str(SCHEMATHESIS), "run", f"{url}/openapi.json", *options, "--checks", CHECKS]
    command += ["--phases", phases, "--max-examples", str(MAX_EXAMPLES), "--seed", "14"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=300, cwd=cwd)
    assert done.returncode == 0, done.stdout[-6000:] + done.stderr[-2000:]
    assert f"Tested: {tested}" in done.stdout, done.stdout[-3000:]
    return int(re.search(r"(\d+) generated", done.stdout)[1]), done.stdout


def test_schemathesis_finds_no_failure_anonymous_or_signed_in(live_server, tmp_path):
    clinic = live_server.clinic()
    clinic.connected_session("FUZZ-1", 20)  # something real for the examples to find
    admin = ["-H", f"Authorization: {clinic.http.headers['Authorization']}"]
    # Signed in before the fuzzing: its wrong passwords (signed decisions) count against
    # the admin's sign-in limit.
    last = ["-H", f"Authorization: {live_server.clinic().http.headers['Authorization']}"]
    keep_signed_in = [option for path in ENDS_SIGN_INS for option in ("--exclude-path", path)]
    anonymous, _ = fuzz(live_server.url, tmp_path, phases="examples,fuzzing", tested=OPERATIONS)
    signed_in, printed = fuzz(
        live_server.url,
        tmp_path,
        *admin,
        *keep_signed_in,
        phases="examples,fuzzing,stateful",
        tested=OPERATIONS - len(ENDS_SIGN_INS),
    )
    links = int(re.search(r"API Links:\s+(\d+) covered", printed)[1])
    scenarios = int(re.search(r"Scenarios:\s+(\d+)", printed)[1])
    ending, _ = fuzz(
        live_server.url,
        tmp_path,
        *last,
        *[option for path in ENDS_SIGN_INS for option in ("--include-path", path)],
        phases="examples,fuzzing",
        tested=len(ENDS_SIGN_INS),
    )
    print(
        f"schemathesis: {anonymous} anonymous + {signed_in} admin cases (stateful: {scenarios}"
        f" scenarios over {links} links) + {ending} that end the sign-in"
    )
    # Operations without parameters make one case each; the others make MAX_EXAMPLES.
    assert min(anonymous, signed_in) >= OPERATIONS * MAX_EXAMPLES // 2
    assert scenarios > 0 and links > 0
