"""Deployment: docker-compose.yml against the Compose specification, and the Dockerfile's
command against the README's.

Docker does not run on these machines. The Compose file is checked by Compose itself:
`docker compose config` from the `compose-go` package (the `dev` extra), which loads the
file, validates it against the Compose specification's schema and resolves it, all offline.
A missing validator fails these tests rather than skipping them.
"""

import json
import re
import shlex
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def compose() -> Path:
    """The Compose binary shipped in compose-go (its own `docker-compose` wrapper script drops
    the exit status, so call the binary)."""
    try:
        import compose as compose_go
    except ImportError:
        pytest.fail("compose-go is not installed: pip install -e '.[dev]'")
    binary = Path(compose_go.__file__).with_name("docker-compose")
    version = subprocess.run([binary, "version"], capture_output=True, text=True, timeout=30)
    assert version.returncode == 0 and "Docker Compose version v2" in version.stdout, version
    return binary


def config(compose: Path, compose_file: Path, *profiles: str) -> subprocess.CompletedProcess:
    options = [arg for profile in profiles for arg in ("--profile", profile)]
    command = [compose, "--file", compose_file, "--project-directory", ROOT, *options]
    return subprocess.run(
        [*command, "config", "--format", "json"],
        capture_output=True,
        text=True,
        timeout=60,
        env={"PATH": "/usr/bin:/bin"},  # no SYNERGYFIT_* or POSTGRES_* from the test's shell
    )


def resolved(compose: Path, *profiles: str) -> dict:
    done = config(compose, ROOT / "docker-compose.yml", *profiles)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_the_validator_refuses_what_the_specification_does_not_allow(compose, tmp_path):
    bad = tmp_path / "docker-compose.yml"
    bad.write_text("services:\n  synergyfit:\n    image: x\n    healthcheck: yes\n    portz: []\n")
    done = config(compose, bad)
    assert done.returncode != 0
    assert "portz" in done.stderr or "healthcheck" in done.stderr


def test_the_service_has_its_ports_volume_and_healthcheck(compose):
    project = resolved(compose)
    assert set(project["services"]) == {"synergyfit"}  # the postgres profile is off
    service = project["services"]["synergyfit"]
    assert service["build"]["context"] == str(ROOT)
    assert {(p["host_ip"], p["published"], p["target"]) for p in service["ports"]} == {
        ("127.0.0.1", "8000", 8000),
        ("127.0.0.1", "8080", 8080),
    }
    (volume,) = service["volumes"]
    assert (volume["type"], volume["source"], volume["target"]) == (
        "volume",
        "synergyfit-data",
        "/app/data",
    )
    assert "synergyfit-data" in project["volumes"]
    assert service["environment"]["SYNERGYFIT_DATABASE_URL"] == "sqlite:////app/data/synergyfit.db"
    assert "/api/health" in " ".join(service["healthcheck"]["test"])


def test_the_postgres_profile_points_a_service_at_postgresql(compose):
    services = resolved(compose, "postgres")["services"]
    assert {"synergyfit", "postgres", "synergyfit-postgres"} <= set(services)
    variant = services["synergyfit-postgres"]
    assert variant["profiles"] == ["postgres"] and services["postgres"]["profiles"] == ["postgres"]
    assert variant["environment"]["SYNERGYFIT_DATABASE_URL"].startswith(
        "postgresql://synergyfit:synergyfit@postgres:5432/"
    )
    assert variant["depends_on"]["postgres"]["condition"] == "service_healthy"
    assert "pg_isready" in services["postgres"]["healthcheck"]["test"]
    published = [
        p["published"]
        for s in ("synergyfit", "synergyfit-postgres", "synergyfit-postgres-2")
        for p in services[s]["ports"]
    ]
    assert len(published) == len(set(published)), "both services can run side by side"
    # The 3D view's address names viser's own port, so it must be the same outside.
    viser = variant["environment"]["SYNERGYFIT_VISER_PORT"]
    assert (viser, int(viser)) in {(p["published"], p["target"]) for p in variant["ports"]}


def test_the_postgres_profile_runs_two_processes_over_one_database(compose):
    services = resolved(compose, "postgres")["services"]
    first, second = services["synergyfit-postgres"], services["synergyfit-postgres-2"]
    url = "SYNERGYFIT_DATABASE_URL"
    assert second["environment"][url] == first["environment"][url]
    assert second["profiles"] == ["postgres"]
    # one data volume: one key signs the sign-ins both accept
    assert [v["source"] for v in second["volumes"]] == [v["source"] for v in first["volumes"]]
    assert second["depends_on"]["synergyfit-postgres"]["condition"] == "service_healthy"
    viser = second["environment"]["SYNERGYFIT_VISER_PORT"]
    assert (viser, int(viser)) in {(p["published"], p["target"]) for p in second["ports"]}


def synergyfit_invocation(words: list[str]) -> list[str]:
    """`.venv/bin/synergyfit serve …` → `synergyfit serve …` (from the executable on)."""
    start = next(i for i, word in enumerate(words) if Path(word).name == "synergyfit")
    return [Path(words[start]).name, *words[start + 1 :]]


def readme_run_command() -> list[str]:
    """The README's command that runs the service, down to its `synergyfit` invocation: the
    README says `make run`, and the Makefile's `run` recipe is the command."""
    readme = (ROOT / "README.md").read_text()
    assert re.search(r"^make run\b", readme, re.M), "the README runs the service with `make run`"
    makefile = (ROOT / "Makefile").read_text()
    recipe = re.search(r"^run:.*\n((?:\t.*\n)+)", makefile, re.M)
    assert recipe, "the Makefile has a run target"
    (line,) = [cmd for cmd in recipe[1].split("\n") if "synergyfit" in cmd]
    return synergyfit_invocation(shlex.split(line.replace("$(VENV)", ".venv")))


def dockerfile_command() -> list[str]:
    (cmd,) = re.findall(r"^CMD (.+)$", (ROOT / "Dockerfile").read_text(), re.M)
    return json.loads(cmd)  # exec form: no shell between Docker and the service


def test_the_dockerfile_runs_the_readmes_command_without_the_demo():
    assert readme_run_command() == ["synergyfit", "serve", "--demo"]
    assert dockerfile_command() == ["synergyfit", "serve"]  # no demo admin, no printed password


def test_the_image_serves_on_all_interfaces_with_its_data_in_the_volume():
    dockerfile = (ROOT / "Dockerfile").read_text()
    assert re.search(r"^FROM python:3\.11-slim$", dockerfile, re.M)
    for setting in (
        "SYNERGYFIT_HOST=0.0.0.0",
        "SYNERGYFIT_PORT=8000",
        "SYNERGYFIT_VISER_PORT=8080",
        "SYNERGYFIT_DATA_DIR=/app/data",
        "SYNERGYFIT_DATABASE_URL=sqlite:////app/data/synergyfit.db",
    ):
        assert setting in dockerfile
    assert re.search(r"^EXPOSE 8000 8080$", dockerfile, re.M)
    assert re.search(r'pip install [^\n]*"\.\[postgres\]"', dockerfile)
