"""Package discovery for the folder-per-concern layout.

Each top-level folder (core/, games/, operator/, ...) is installed as ``zenswarm.<folder>``. The
folders carry no ``__init__.py`` at their top, so ``operator/`` can never shadow the standard
library's ``operator`` module when Python runs from the repository root. Every subfolder holding
Python files becomes a subpackage; listing them by walking the tree keeps the list honest (a test
imports every one).
"""

from pathlib import Path

from setuptools import setup

ROOT = Path(__file__).parent
FOLDERS = ["core", "cli", "coverage", "agents", "games", "hsi", "operator", "bridge", "simworld", "runtime", "reach", "control"]


def discover():
    packages, package_dir = [], {}
    for folder in FOLDERS:
        for path in sorted([ROOT / folder, *(p for p in (ROOT / folder).rglob("*") if p.is_dir())]):
            if "__pycache__" in path.parts or not any(path.glob("*.py")):
                continue
            rel = path.relative_to(ROOT)
            name = "zenswarm." + ".".join(rel.parts)
            packages.append(name)
            package_dir[name] = rel.as_posix()
    return packages, package_dir


if __name__ == "__main__":  # setuptools runs this file as __main__; tests import discover()
    packages, package_dir = discover()
    # data files the libraries read at run time (shipped scenarios of the games, the web console's page)
    setup(packages=packages, package_dir=package_dir,
          package_data={"zenswarm.games": ["data/*.toml"], "zenswarm.operator.web": ["static/*"]})
