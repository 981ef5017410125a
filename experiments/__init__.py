"""Command-line entry points, configs, sweeps, results and plots of the project."""

try:  # equilibrium's import runs the package-layout check (equilibrium/_packages.py)
    from equilibrium import _packages  # noqa: F401
except ImportError as exc:  # `equilibrium` is another distribution's package
    raise ImportError(f"collective-choice: {exc}; the top-level package 'equilibrium' is not this project's") from exc
