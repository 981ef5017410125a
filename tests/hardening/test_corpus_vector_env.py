"""Bad-input corpus, the vectorized deviation env (``envs.deviation_vector``, issue 8).

Skipped until that module is on the branch. Same rules as :mod:`tests.hardening.corpus`: every bad
input raises the stated type with a phrase naming the argument; valid inputs are checked.
"""

from __future__ import annotations

import numpy as np
import pytest

from .corpus import bad, good, params, run

vector = pytest.importorskip("envs.deviation_vector")

E, T, R = ValueError, TypeError, RuntimeError


def venv(**kw):
    args = dict(num_envs=3, n_agents=4, preset="paper_binary")
    args.update(kw)
    return vector.DeviationVectorEnv(**args)


def reset(**kw):
    env = venv()
    env.reset(**kw)
    return env


def stepped(actions):
    env = venv()
    env.reset(seed=0)
    return env.step(actions)


CASES = [
    bad("vec-num-envs-zero", lambda: venv(num_envs=0), E, "num_envs must be an integer >= 1"),
    bad("vec-num-envs-fraction", lambda: venv(num_envs=1.5), E, "num_envs must be an integer >= 1"),
    bad("vec-autoreset", lambda: venv(autoreset_mode="sometimes"), E, "autoreset_mode must be"),
    bad("vec-render-mode", lambda: venv(render_mode="human"), E, "render_mode must be None or 'rgb_array'"),
    bad("vec-n-agents-one", lambda: venv(n_agents=1), E, "n_agents must be an integer >= 2"),
    bad("vec-seed-list-length", lambda: reset(seed=[0, 1]), E, "seed must be None, an int or a list of 3 seeds"),
    bad("vec-seed-negative", lambda: reset(seed=-1), E, "seed must be None or an integer >= 0"),
    bad("vec-seed-fraction", lambda: reset(seed=1.5), T, "seed must be None or an integer >= 0"),
    bad("vec-seed-string", lambda: reset(seed="abc"), T, "seed must be None or an integer >= 0"),
    bad("vec-options-string", lambda: reset(options="X0"), T, "options must be None or a dict"),
    bad("vec-options-unknown", lambda: reset(options={"x0": 1}), E, "unknown reset option(s) ['x0']"),
    bad("vec-deviator-range", lambda: reset(options={"deviator": 9}), E, "options['deviator'] must be an integer"),
    bad("vec-X0-shape", lambda: reset(options={"X0": np.zeros((2, 2))}), E, "options['X0'] must have shape"),
    bad("vec-X0-nan", lambda: reset(options={"X0": np.full((4, 2), np.nan)}), E, "options['X0'] must be finite"),
    bad("vec-X0-huge", lambda: reset(options={"X0": np.full((4, 2), 1e200)}), E,
        "options['X0'] must have entries of magnitude"),
    bad("vec-X0-complex", lambda: reset(options={"X0": np.full((4, 2), 1j)}), T,
        "options['X0'] must be an array of real numbers"),
    bad("vec-step-before-reset", lambda: venv().step(np.zeros((3, 2))), R, "step() called before reset()"),
    bad("vec-step-shape", lambda: stepped(np.zeros((2, 2))), E, "actions must have shape (3, 2)"),
    bad("vec-step-nan", lambda: stepped(np.full((3, 2), np.nan)), E, "actions must be finite"),
    bad("vec-step-string", lambda: stepped([["a", "b"]] * 3), T, "actions must be a real array"),
    bad("vec-step-complex", lambda: stepped(np.full((3, 2), 1j)), T, "actions must be a real array"),
    good("vec-step-valid", lambda: stepped(np.zeros((3, 2)))[1], lambda r: r.shape == (3,) and np.all(np.isfinite(r))),
    good("vec-seed-list", lambda: reset(seed=[0, 1, 2]).k, lambda k: k == 0),
]


@params(CASES)
def test_corpus(case):
    run(case)
