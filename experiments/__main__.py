"""``python -m experiments``: the ``collective-choice`` command line."""

from experiments.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
