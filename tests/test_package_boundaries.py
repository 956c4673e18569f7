"""The package boundaries of ARCHITECTURE.md, checked on every import statement."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
WEB_AND_DB = {
    "fastapi",
    "starlette",
    "uvicorn",
    "sqlalchemy",
    "alembic",
    "geoalchemy2",
    "celery",
    "kombu",
    "redis",
    "pydantic",
    "pydantic_settings",
    "mapping_service",
}
FORBIDDEN = {
    "geometry": {"torch", "cv2", "av", "calibration", "fusion", "model", "sim"} | WEB_AND_DB,
    "calibration": {"torch", "model", "sim"} | WEB_AND_DB,
    "fusion": {"torch", "cv2", "model", "sim", "calibration"} | WEB_AND_DB,
    "model": {"sim", "calibration"} | WEB_AND_DB,
    "sim": {"torch", "model", "calibration"} | WEB_AND_DB,
}


def imported_modules(source: str) -> set[str]:
    """Dotted names of everything a module imports (absolute imports only)."""
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
            names.update(f"{node.module}.{alias.name}" for alias in node.names)
    return names


#: The one `lanemap` command has offline subcommands (ARCHITECTURE.md, CLI): `train` (in its own
#: module) drives the training loop itself and `eval` scores OpenLane files with the metric;
#: everything else in the service reaches the networks through model.inference.
CLI = ("mapping_service/cli/main.py", "mapping_service/cli/train.py")
OFFLINE_MODULES = ("model.depth_trainer", "model.lane_trainer", "model.openlane_files")


def violations(package: str, source: str, path: str = "") -> set[str]:
    bad = set()
    for name in imported_modules(source):
        top = name.split(".")[0]
        if top in FORBIDDEN.get(package, set()):
            bad.add(name)
        through_seam = name.startswith("model.inference")
        offline = path in CLI and name.startswith(OFFLINE_MODULES)
        if package == "mapping_service" and top == "model" and not (through_seam or offline):
            bad.add(name)
    return bad


@pytest.mark.parametrize("package", [*FORBIDDEN, "mapping_service"])
def test_package_imports_respect_the_architecture(package):
    files = sorted((REPO / package).rglob("*.py"))
    assert files, f"package {package} has no modules"
    found = {}
    for f in files:
        rel = str(f.relative_to(REPO))
        found[rel] = sorted(violations(package, f.read_text(), rel))
    assert {k: v for k, v in found.items() if v} == {}


def test_the_checker_catches_violations():
    assert violations("geometry", "import torch\nfrom sqlalchemy.orm import Session\n") == {
        "torch",
        "sqlalchemy.orm",
        "sqlalchemy.orm.Session",
    }
    assert violations("mapping_service", "from model.depth import DepthNet") != set()
    assert violations("mapping_service", "from model.inference import LaneDetector") == set()
    assert violations("mapping_service", "from model.depth_trainer import train") != set()
    assert violations("mapping_service", "from model.depth_trainer import train", CLI[1]) == set()
    main_py = CLI[0]
    assert (
        violations("mapping_service", "from model.openlane_files import evaluate", main_py) == set()
    )
    assert violations("mapping_service", "from model.openlane_files import evaluate") != set()
    assert (
        violations("sim", "import numpy as np\nfrom geometry.camera import PinholeCamera") == set()
    )


def test_the_api_process_loads_no_network():
    """Only worker code reaches ``model``: the API answers without torch in its process."""
    import subprocess
    import sys

    code = (
        "import sys, mapping_service.api.app; print('torch' in sys.modules, 'model' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert out.stdout.split() == ["False", "False"], out.stderr[-2000:]
