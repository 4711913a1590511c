"""The arrows between the project's packages point one way, at every level.

Every import of every module (function-level ones included) is read from the source, so an
arrow that runs back up fails here before it can become a cycle.
"""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

BASE = {"personalizer", "storage"}
SHARED = BASE | {"backend.contracts", "backend.schemas", "backend.settings"}
ALLOWED = {
    "personalizer": {"personalizer"},
    "storage": {"storage"},
    "backend.contracts": {"storage"},
    "backend.schemas": BASE,
    "backend.settings": BASE,
    "backend.live": SHARED | {"backend.live"},
    "backend.views": SHARED | {"backend.views", "backend.live"},
    "backend.api": SHARED | {"backend.api", "backend.live", "backend.views"},
    "backend.local": SHARED | {"backend.local", "backend.live"},
    "backend.clients": SHARED | {"backend.clients", "backend.local"},
}
"""What each layer may import of the project; the rest of `backend` (app, cli, serve, clinic)
composes the layers and may import any of them."""


def layer_of(module: str) -> str | None:
    for layer in sorted(ALLOWED, key=len, reverse=True):
        if module == layer or module.startswith(layer + "."):
            return layer
    return None


def imports(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found |= {f"{node.module}.{alias.name}" for alias in node.names}
    return {name for name in found if name.split(".")[0] in {"backend", "personalizer", "storage"}}


def project_modules():
    for package in ("personalizer", "storage", "backend"):
        for path in sorted((ROOT / package).rglob("*.py")):
            yield ".".join(path.relative_to(ROOT).with_suffix("").parts), path


def test_every_layer_imports_only_what_it_may():
    wrong = []
    for module, path in project_modules():
        layer = layer_of(module)
        if layer is None:
            continue
        for target in imports(path):
            if layer_of(target) not in ALLOWED[layer]:
                wrong.append(f"{module} imports {target}")
    assert wrong == []


def test_the_check_sees_an_arrow_that_runs_back(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from backend.api.routes import sessions\n")
    assert imports(bad) == {"backend.api.routes.sessions"}
    assert layer_of("backend.api.routes.sessions") not in ALLOWED["backend.live"]


def test_no_test_module_imports_another():
    """Tests share what they share through tests/helpers.py, tests/browser.py and the
    conftest files, never by importing a test module (whose tests would then run twice)."""
    wrong = []
    for path in sorted((ROOT / "tests").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = []
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            wrong += [
                f"{path.relative_to(ROOT)} imports {name}"
                for name in names
                if name.startswith("tests.") and name.rsplit(".", 1)[-1].startswith("test_")
            ]
    assert wrong == []
