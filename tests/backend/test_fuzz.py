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


class Fuzz:
    """One schemathesis run, started at once (its cache in `cwd`, not the repository)."""

    def __init__(self, url: str, cwd: Path, *options: str, phases: str, tested: int) -> None:
        command = [str(SCHEMATHESIS), "run", f"{url}/openapi.json", *options, "--checks", CHECKS]
        command += ["--phases", phases, "--max-examples", str(MAX_EXAMPLES), "--seed", "14"]
        cwd.mkdir(exist_ok=True)
        self.tested = tested
        self.process = subprocess.Popen(
            command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=cwd
        )

    def result(self) -> tuple[int, str]:
        """The cases it made, and what it printed, once it passed."""
        try:
            stdout, stderr = self.process.communicate(timeout=300)
        finally:
            self.stop()
        assert self.process.returncode == 0, stdout[-6000:] + stderr[-2000:]
        assert f"Tested: {self.tested}" in stdout, stdout[-3000:]
        return int(re.search(r"(\d+) generated", stdout)[1]), stdout

    def stop(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.wait()


def test_schemathesis_finds_no_failure_anonymous_or_signed_in(live_server, tmp_path):
    clinic = live_server.clinic()
    clinic.connected_session("FUZZ-1", 20)  # something real for the examples to find
    admin = ["-H", f"Authorization: {clinic.http.headers['Authorization']}"]
    # Signed in before the fuzzing: its wrong passwords (signed decisions) count against
    # the admin's sign-in limit.
    last = ["-H", f"Authorization: {live_server.clinic().http.headers['Authorization']}"]
    keep_signed_in = [option for path in ENDS_SIGN_INS for option in ("--exclude-path", path)]
    # The anonymous and the admin's runs side by side (neither needs the other's records).
    anonymous_run = Fuzz(
        live_server.url, tmp_path / "anonymous", phases="examples,fuzzing", tested=OPERATIONS
    )
    admin_run = Fuzz(
        live_server.url,
        tmp_path / "admin",
        *admin,
        *keep_signed_in,
        phases="examples,fuzzing,stateful",
        tested=OPERATIONS - len(ENDS_SIGN_INS),
    )
    try:
        (anonymous, _), (signed_in, printed) = anonymous_run.result(), admin_run.result()
    finally:
        admin_run.stop()
    links = int(re.search(r"API Links:\s+(\d+) covered", printed)[1])
    scenarios = int(re.search(r"Scenarios:\s+(\d+)", printed)[1])
    ending, _ = Fuzz(
        live_server.url,
        tmp_path / "ending",
        *last,
        *[option for path in ENDS_SIGN_INS for option in ("--include-path", path)],
        phases="examples,fuzzing",
        tested=len(ENDS_SIGN_INS),
    ).result()
    print(
        f"schemathesis: {anonymous} anonymous + {signed_in} admin cases (stateful: {scenarios}"
        f" scenarios over {links} links) + {ending} that end the sign-in"
    )
    # Operations without parameters make one case each; the others make MAX_EXAMPLES.
    assert min(anonymous, signed_in) >= OPERATIONS * MAX_EXAMPLES // 2
    assert scenarios > 0 and links > 0
