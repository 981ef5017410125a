"""The import-time check that the four top-level packages are this project's.

The project's importable packages are ``envs``, ``equilibrium``, ``agents`` and ``experiments`` (the
layout the project was specified with; README, "Packaging"). These are common names: another
installed distribution may provide a top-level ``envs`` or ``experiments`` too, and whichever comes
first on ``sys.path`` wins. :func:`check_layout` (run when ``equilibrium`` is imported, which every
one of the four packages does first) makes that a clear ImportError instead of an AttributeError
deep inside an unrelated package.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

PACKAGES = ("envs", "equilibrium", "agents", "experiments")


def check_layout() -> None:
    """Raise ImportError naming the culprit if one of :data:`PACKAGES` resolves outside this project."""
    root = Path(__file__).resolve().parent.parent
    for name in PACKAGES:
        spec = importlib.util.find_spec(name)
        origin = Path(spec.origin).resolve() if spec is not None and spec.origin else None
        if origin is None or origin != root / name / "__init__.py":
            from importlib.metadata import packages_distributions

            others = sorted(set(packages_distributions().get(name, ())) - {"collective-choice"})
            raise ImportError(
                f"collective-choice: the top-level package {name!r} resolves to {origin or 'nothing'}, not to "
                f"{root / name} (this project's); "
                + (f"the distribution(s) {', '.join(others)} also install a package {name!r}; " if others else "")
                + "uninstall the other one or put this project first on sys.path (e.g. run from its checkout)")


check_layout()
