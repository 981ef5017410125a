"""Train and evaluate one RL deviator from the command line: ``python -m agents.train``.

CleanRL-shaped: one dataclass, :class:`RLExperiment`, holds every setting of an RL experiment, and its
fields *are* the command-line flags (``--method ppo_hybrid --n-agents 10 --setting known …``, help from
the field's metadata, defaults from the field's default), so a run is fully described by the
dataclass (written next to the saved deviator as ``experiment.json``). The method names and recipes
are those of :mod:`agents.methods`.

    python -m agents.train --method ppo_hybrid --n-agents 2 --profile quick --save runs/ppo_hybrid_N2

prints the paired evaluation (gain, exact gain, one-step ceiling, shares with 95 % intervals) and, with
``--save``, writes the deviator (``Deviator.save``: model, VecNormalize statistics, meta with the full
recipe) and ``evaluation.json``.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .dataclass_cli import add_dataclass_arguments, dataclass_from_args
from .methods import DEFAULT_METHOD

__all__ = ["RLExperiment", "add_dataclass_arguments", "dataclass_from_args", "main", "run"]


@dataclass(frozen=True)
class RLExperiment:
    """Every setting of one RL deviator experiment (its fields are the CLI flags)."""

    method: str = field(default=DEFAULT_METHOD, metadata={"help": "registered RL method (agents.methods)"})
    n_agents: int = field(default=2, metadata={"help": "N, the population size (>= 2)"})
    preset: str = field(default="paper_binary", metadata={"help": "game preset (equilibrium.presets)"})
    setting: str = field(default="distribution", metadata={
        "help": "distribution: X0 ~ P0 every episode (section 4); known: one fixed X0 (section 3)"})
    profile: str = field(default="quick", metadata={"help": "training profile: test, quick, full"})
    seed: int = field(default=0, metadata={"help": "training seed"})
    timesteps: int | None = field(default=None, metadata={"help": "override of the profile's budget"})
    eval_episodes: int | None = field(default=None, metadata={"help": "paired evaluation episodes"})
    eval_seed: int = field(default=10**6, metadata={"help": "first evaluation episode seed"})
    x0_seed: int = field(default=0, metadata={"help": "seed of the fixed X0 (setting known)"})
    save: str | None = field(default=None, metadata={"help": "directory to save the deviator in"})
    progress: bool = field(default=False, metadata={"help": "show SB3's progress bar"})

    def __post_init__(self):
        from .methods import method

        method(self.method)
        if self.setting not in ("distribution", "known"):
            raise ValueError(f"setting must be 'distribution' or 'known', got {self.setting!r}")
        if self.n_agents < 2:
            raise ValueError(f"n_agents must be >= 2, got {self.n_agents}")

    def task(self):
        """The :class:`~agents.deviators.DeviationTask` of the experiment (before the method's form)."""
        from .deviators import DeviationTask

        mode = "fixed" if self.setting == "known" else "resample"
        return DeviationTask(n_agents=self.n_agents, preset=self.preset, initial_states=mode, x0_seed=self.x0_seed)


def run(exp: RLExperiment, log=print, callback=None) -> dict:
    """Train ``exp``'s deviator, evaluate it paired, optionally save; returns the evaluation summary."""
    from .deviators import evaluate_deviator
    from .methods import train_method
    from .profiles import profile as get_profile

    t0 = time.perf_counter()
    dev = train_method(exp.method, exp.task(), exp.profile, seed=exp.seed, timesteps=exp.timesteps,
                       progress_bar=exp.progress, callback=callback)
    E = exp.eval_episodes if exp.eval_episodes is not None else get_profile(exp.profile).eval_episodes
    ev = evaluate_deviator(dev, n_episodes=E, eval_seed=exp.eval_seed)
    out = {"experiment": asdict(exp), "recipe": dev.recipe, **ev.summary(),
           "total_wall_time": time.perf_counter() - t0}
    log(str(ev))
    if exp.save is not None:
        path = dev.save(exp.save)
        (Path(path) / "experiment.json").write_text(json.dumps(asdict(exp), indent=2))
        (Path(path) / "evaluation.json").write_text(json.dumps(out, indent=2, default=float))
        log(f"saved to {path}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m agents.train", description=__doc__.split("\n\n")[0])
    add_dataclass_arguments(ap, RLExperiment)
    args = ap.parse_args(argv)
    try:
        exp = dataclass_from_args(RLExperiment, args)
    except (ValueError, TypeError) as exc:
        ap.error(str(exc))
    run(exp, log=lambda s: print(s, flush=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
