"""Every folder with Python files installs as a package and every module imports (no import-time side effects)."""

import importlib
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from setup import FOLDERS, discover  # noqa: E402

PACKAGES, _ = discover()


@pytest.mark.parametrize("package", PACKAGES)
def test_package_and_its_modules_import(package):
    module = importlib.import_module(package)
    for info in pkgutil.iter_modules(module.__path__):
        importlib.import_module(f"{package}.{info.name}")


def test_every_top_level_folder_is_a_package():
    assert {p.split(".")[1] for p in PACKAGES} == {f for f in FOLDERS if any((ROOT / f).rglob("*.py"))}


def test_operator_folder_does_not_shadow_stdlib():
    out = subprocess.run([sys.executable, "-c", "import operator, numpy; print(operator.__file__)"],
                         cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert "site-packages" not in out and out.strip().endswith("operator.py") and str(ROOT) not in out


def test_the_scenario_schema_imports_no_area_package():
    """Every process reads the scenario; its schema (core/) must not pull an area package in."""
    code = ("import sys, zenswarm.core.scenario; "
            "print(sorted({m.split('.')[1] for m in sys.modules if m.startswith('zenswarm.')}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert eval(out) == ["core"], out


def test_core_imports_nothing_above_it():
    """core/ is the bottom layer (wire, session, fields, schema): orchestration lives in runtime/."""
    above = sorted(set(FOLDERS) - {"core"})
    offenders = [f"{path.relative_to(ROOT)}: {line.strip()}"
                 for path in sorted((ROOT / "core").rglob("*.py"))
                 for line in path.read_text().splitlines()
                 if any(f"zenswarm.{name}" in line for name in above)]
    assert offenders == [], offenders


def test_numba_imports_from_the_repository_root():
    """numba imports `coverage`; from the root that name must still be coverage.py, not our folder."""
    out = subprocess.run([sys.executable, "-c", "import numba, coverage; print(coverage.__file__)"],
                         cwd=ROOT, capture_output=True, text=True)
    assert out.returncode == 0 and "site-packages" in out.stdout, out.stderr[-500:]
