"""The `synergyfit` command answers quickly: its help imports no subcommand's heavy modules; the
HTTP layer's error mapping does not import the numerics; the log level is a setting."""

import json
import subprocess
import sys

import pytest

from backend.settings import Settings

HEAVY = ("numpy", "scipy", "fastapi", "sqlalchemy", "matplotlib", "pydantic")


def loaded_by(code: str) -> tuple[set[str], str]:
    """The top-level packages a fresh interpreter has imported after running `code`, and what
    `code` printed."""
    probe = (
        "import contextlib, json, sys\n"
        "with contextlib.redirect_stdout(sys.stderr), contextlib.suppress(SystemExit):\n"
        + "".join(f"    {line}\n" for line in code.splitlines())
        + "print(json.dumps(sorted(m.split('.')[0] for m in sys.modules)))\n"
    )
    answer = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, check=True, timeout=60
    )
    return set(json.loads(answer.stdout)), answer.stderr


def test_help_imports_none_of_the_heavy_modules():
    loaded, printed = loaded_by("from backend.cli import main\nmain(['--help'])")
    assert "serve" in printed  # the help was printed
    assert loaded.isdisjoint(HEAVY), loaded & set(HEAVY)


def test_the_error_mapping_imports_no_numerics():
    loaded, _ = loaded_by("import backend.api.errors")
    assert "fastapi" in loaded
    assert loaded.isdisjoint({"numpy", "scipy", "personalizer"})


@pytest.mark.parametrize("given", ["warning", "DEBUG"])
def test_the_log_level_is_a_setting(monkeypatch, given):
    monkeypatch.setenv("SYNERGYFIT_LOG_LEVEL", given)
    assert Settings().log_level == given.upper()


def test_an_unknown_log_level_is_refused(monkeypatch):
    monkeypatch.setenv("SYNERGYFIT_LOG_LEVEL", "loud")
    with pytest.raises(ValueError, match="log_level"):
        Settings()
