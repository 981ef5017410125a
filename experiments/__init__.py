"""Command-line entry points, configs, sweeps, results and plots of the project."""

try:  # equilibrium's import runs the package-layout check (equilibrium/_packages.py)
    from equilibrium import _packages  # noqa: F401
except ModuleNotFoundError as exc:  # `equilibrium` is another distribution's package (it has no _packages)
    if exc.name != "equilibrium._packages":
        raise  # a genuine import error inside this project: shown as it is
    raise ImportError(f"collective-choice: {exc}; the top-level package 'equilibrium' is not this project's") from exc
