"""Reproductions of the paper's experiments (``avp-opt experiment NAME``).

Each experiment writes ``NAME.csv`` (its table), ``NAME.md`` (our numbers beside the paper's,
with trial counts and confidence intervals, and a paragraph on where we agree and differ) and
``NAME.png``. Work is spread over an :class:`~avp_opt.experiments.executor.Executor` (local
processes, or Dask); results depend only on the seed.

=================  ===========================================================================
name               paper
=================  ===========================================================================
fov-velocity       table "FoV percent": time and path in view against the impact velocities
fov-ablation       table "FoV ablation": FoV constraint on/off x impact velocity fixed/free
start-offsets      table "FoV lateral motion": lateral and height offsets of the start
anticipation       table "anti error": anticipated against actual state at each switch
oneshot-vs-avp     table "sim center error": interception error and success, one-shot vs AVP
lateral-error      table "lateral error": AVP's interception error from off-axis starts
noise              figure "Sensor noise": tracking RMSE against estimate noise
localization       figure "target localization": tag localisation error against distance
solver-timing      table "solving time": QP backends against the SQP discretisation
rigid-body         none (ours): the rigid-body NLP beside the flatness QP, on the real inputs
robustness         none (ours only): randomised campaign, every plan re-checked densely
moving-pad         none (future work): AVP vs one-shot onto a pad moving at 0.5 to 2 m/s
=================  ===========================================================================
"""

from __future__ import annotations

import importlib

from .base import Comparison, Experiment, ExperimentOutput, RunConfig, write_outputs
from .executor import DaskExecutor, Executor, ExecutorError, LocalExecutor, make_executor

__all__ = [
    "EXPERIMENT_NAMES",
    "Comparison",
    "DaskExecutor",
    "Executor",
    "ExecutorError",
    "Experiment",
    "ExperimentOutput",
    "LocalExecutor",
    "RunConfig",
    "get_experiment",
    "make_executor",
    "run_experiment",
    "write_outputs",
]

EXPERIMENT_NAMES = (
    "fov-velocity",
    "fov-ablation",
    "start-offsets",
    "fov-closed-loop",
    "anticipation",
    "oneshot-vs-avp",
    "lateral-error",
    "noise",
    "localization",
    "solver-timing",
    "rigid-body",
    "robustness",
    "moving-pad",
)
"""The experiments, by CLI name; each lives in the module of the same name (dashes as
underscores) as ``EXPERIMENT``."""


def get_experiment(name: str) -> Experiment:
    """The registered experiment ``name``; ``KeyError`` naming the choices otherwise."""
    if name not in EXPERIMENT_NAMES:
        raise KeyError(f"unknown experiment {name!r}: choose one of {', '.join(EXPERIMENT_NAMES)}")
    module = importlib.import_module(f".{name.replace('-', '_')}", __name__)
    exp = module.EXPERIMENT
    if not isinstance(exp, Experiment) or exp.name != name:
        raise TypeError(f"module {module.__name__} does not define EXPERIMENT {name!r}")
    return exp


def run_experiment(name: str, config: RunConfig, out_dir=None) -> ExperimentOutput:
    """Run ``name`` with ``config``; with ``out_dir``, also write its three files there."""
    out = get_experiment(name).run(config)
    if out_dir is not None:
        write_outputs(out, out_dir)
    return out
