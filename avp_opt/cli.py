"""The ``avp-opt`` command line.

Exit codes: 0 success, 2 bad input (one line on stderr), 3 no trajectory can meet the request,
4 solver failure, 5 code generation failure, 6 an optional extra not installed (e.g. the camera
stack for the rendered detector; :data:`avp_opt.errors.EXIT_CODES`), 1 an experiment's executor
failed (Dask missing or its scheduler unreachable).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import subprocess
import sys
from collections.abc import Sequence
from pathlib import Path

from tqdm import tqdm

from . import __version__
from .avp import AvpSettings, run_episode
from .avp.plots import plot_episode
from .avp.settings import NOISE_MODELS
from .codegen.export import build_c, export_c
from .codegen.ocp_export import bench_ocp, build_ocp, check_ocp_export, export_ocp
from .compare import CompareSettings, run_compare, write_report
from .errors import EXIT_CODES, AvpError, ScenarioError
from .experiments import (
    EXPERIMENT_NAMES,
    RunConfig,
    make_executor,
    run_experiment,
    write_outputs,
)
from .formulations.fov import PROGRESS_SHARE
from .planner import plan, summary
from .plotting import plot_trajectory
from .scenario import Perch, PlannerSettings, Scenario, load_scenario, scenario_from_flags
from .sim.flight_limits import flight_scenario
from .solvers import BACKENDS, DEFAULT_FALLBACK, DEFAULT_SOLVER
from .trajectory import Trajectory
from .view import load_view_source, write_view

__all__ = ["main", "build_parser"]


class _Parser(argparse.ArgumentParser):
    """argparse that reports bad usage as one line and exit code 2 (no usage dump)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"avp-opt: error: {message} (see --help)\n")


def _velocity(text: str) -> float | None:
    if text.lower() == "free":
        return None
    try:
        return float(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"expected a number in m/s or 'free', got {text!r}") from e


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="avp-opt",
        description="Active Visual Perching: plan, check and simulate quadrotor perching "
        "maneuvers on surfaces inclined up to 90 degrees.",
    )
    parser.add_argument("--version", action="version", version=f"avp-opt {__version__}")
    parser.add_argument("-v", "--verbose", action="store_true", help="log progress to stderr")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser(
        "plan",
        help="plan one perching trajectory",
        description="Plan a perching trajectory (QP on flat-output splines, exact Sturm thrust "
        "checks with time extension) and write it as avp_opt.trajectory/1 JSON. Give a scenario "
        "file, or place the pad relative to the start (0, 0, 1.5) m with the flags.",
    )
    _add_scenario_flags(p, motion=True)
    p.add_argument("--out", type=Path, required=True, help="output trajectory JSON file")
    p.add_argument("--plot", type=Path, help="also draw the path and thrust to this PNG")
    p.set_defaults(func=_cmd_plan)

    p = sub.add_parser(
        "simulate",
        help="fly one closed-loop perching episode (AVP or one-shot)",
        description="Fly a closed-loop episode: rigid-body dynamics, geometric controller, noisy "
        "state estimate, front camera with an AprilTag detector, and either Active Visual "
        "Perching (replanning at 30 Hz with anticipation) or a one-shot plan. Prints the metrics "
        "table; the scenario's pad is the truth, the planner only sees the detections.",
    )
    _add_scenario_flags(p, motion=True)
    p.add_argument("--mode", choices=MODES, default="avp", help="avp (default) or oneshot")
    p.add_argument("--seed", type=int, default=0, help="random seed of the episode (default 0)")
    p.add_argument(
        "--detection",
        choices=DETECTION_MODES,
        default="rendered",
        help="rendered frames through the AprilTag detector (default) or the fast analytic model",
    )
    p.add_argument(
        "--noise",
        type=float,
        help="scale S of the state-estimate error model: every standard deviation of "
        "--noise-model times S (default 1; 0: a perfect estimate). The vio model: a "
        "time-correlated velocity error of 2.5 cm/s (1 s correlation) integrated into position, "
        "a correlated attitude error of 0.003 rad, and white noise of 1 mm, 5 mm/s, 0.001 rad, "
        "0.01 rad/s; the white model: white noise of 5 mm, 2 cm/s, 0.002 rad, 0.01 rad/s",
    )
    p.add_argument(
        "--noise-model",
        choices=("vio", "white"),
        default="vio",
        help="state-estimate error model (default vio: correlated and drifting, as a "
        "visual-inertial odometry's; white: white noise at 300 Hz)",
    )
    p.add_argument(
        "--noise-in",
        choices=("estimate", "control"),
        default="estimate",
        help="where the error acts: the estimate that the controller, the camera mapping and "
        "the planner use (default), or the control law alone (the paper's noise protocol)",
    )
    p.add_argument(
        "--flight-limits",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="fly a 250 g quadrotor's limits where the scenario's [vehicle] leaves them unset "
        "(default on: moment 0.17 N m, yaw moment 0.03 N m, body rate 15 rad/s, saturated by "
        "the simulator and respected by every plan; --no-flight-limits flies the vehicle as "
        "given)",
    )
    p.add_argument("--drift", type=float, default=0.0, help="state-estimate drift speed, m/s")
    p.add_argument(
        "--pad-motion",
        choices=("auto", "static", "constant-velocity"),
        default="auto",
        help="the pad filter's model: the centre alone, or the centre and its velocity "
        "(default auto: constant-velocity when the pad moves)",
    )
    p.add_argument(
        "--hover",
        type=float,
        metavar="S",
        help="oneshot mode: hover S seconds collecting detections, then plan once from the "
        "fused estimate (default 0: plan from the first detection)",
    )
    p.add_argument(
        "--latency", type=float, help="planning latency floor, s (default 1/30: one replan period)"
    )
    p.add_argument(
        "--measured-latency",
        action="store_true",
        help="use the planner's measured wall-clock latency when above the floor "
        "(the episode then depends on the machine's speed)",
    )
    p.add_argument(
        "--json",
        type=Path,
        help="write the metrics and the log a viewer needs (avp_opt.episode/1: the true state at "
        "50 Hz, every flown plan, every detection; avp-opt view draws it) to this file",
    )
    p.add_argument("--plots", type=Path, help="write the episode's plots into this folder")
    p.set_defaults(func=_cmd_simulate)

    p = sub.add_parser(
        "view",
        help="write an interactive HTML page of an episode or a trajectory file",
        description="Write one self-contained HTML page (plotly, works offline) of an episode "
        "file (avp_opt.episode/1, avp-opt simulate --json: the flown path, the pad, b3 arrows, "
        "the camera's view, the flown plans with a time slider, the detections, the thrust and "
        "the body rate) or of a trajectory file (avp_opt.trajectory/1, avp-opt plan --out: the "
        "planned path, the pad, b3 arrows, the camera along the path, the thrust against the "
        "vehicle's limits). The file's schema chooses.",
    )
    p.add_argument(
        "file", type=Path, metavar="FILE.json", help="an episode or a trajectory JSON file"
    )
    p.add_argument("--out", type=Path, required=True, help="output HTML file")
    p.add_argument(
        "--scenario",
        type=Path,
        help="scenario TOML file supplying what the file does not hold: an episode file's pad, "
        "camera and vehicle limits when it has no log.pad/log.camera/log.scenario; a trajectory "
        "file's camera, tag size, body-rate limit and attitude window (default: the "
        "conventions' 70 deg front camera)",
    )
    p.set_defaults(func=_cmd_view)

    p = sub.add_parser(
        "compare",
        help="compare the linearised QP with the nonlinear SQP formulations on one scenario",
        description="Plan with the perception-aware QP, then solve the polynomial-coefficient NLP "
        "(exact FoV cone) and the discretised NLP (flat-state setpoints, as in the paper's ACADOS "
        "comparison) with CasADi sqpmethod and ipopt, starting from the QP's answer. Writes "
        "compare.csv, compare.md (with the paper's table 'solving time') and compare_paths.png.",
    )
    _add_scenario_flags(p)
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--quick", action="store_true", help="2 repeats, a 50 ms step, fewer solvers (seconds)"
    )
    p.add_argument("--repeats", type=_positive_int, help="solves per row for the timing")
    p.add_argument(
        "--step",
        type=_positive_float,
        action="append",
        help="step of the discretised NLP, s (repeatable; default 0.02, quick 0.05)",
    )
    p.add_argument(
        "--no-fine", action="store_true", help="skip the paper's 1 ms discretisation (full mode)"
    )
    p.set_defaults(func=_cmd_compare)

    p = sub.add_parser(
        "export",
        help="write the replanning step as a self-contained C library (libc and libm only)",
        description="Generate the perching QP of the scenario's fixed part (degree, segments, FoV "
        "points, perching conditions) as C from the same CasADi models, with the dense "
        "dual active-set QP solver (and, with --formulation sqp, an SQP on the exact FoV cone), "
        "the interval-arithmetic thrust bound check, a header "
        "(avp_replan.h), an example program, a Makefile and a CMakeLists.txt. The pad "
        "velocity is a run-time input (a translating pad is planned in its frame); "
        "--pad-velocity sets the example request's.",
    )
    _add_scenario_flags(p, backend_flag=False, motion=True)
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--solver",
        dest="c_solver",
        default="dual-active-set",
        help="QP solver of the C library: dual-active-set (the only one; the C export guide, "
        "docs/guide/c-export.md, says why not CasADi's qrqp)",
    )
    p.add_argument(
        "--formulation",
        default="qp",
        help="formulation of the C library: qp (the linearised QP of the replanning step, "
        "default) or sqp (its first FoV pass, then SQP iterations on the exact cone)",
    )
    p.add_argument(
        "--build",
        action="store_true",
        help="also build it with make and run the example on the scenario",
    )
    p.set_defaults(func=_cmd_export)

    p = sub.add_parser(
        "export-ocp",
        help="write the structured SQP of the discretised NLP as C (links CasADi's fatrop or "
        "HPIPM, and BLASFEO)",
        description="Generate, with CasADi's code generation, the solver of the scenario's "
        "discretised NLP (the one avp-opt compare solves, from the QP plan's setpoints): fatrop, "
        "or sqpmethod over HPIPM. A separate target from `export`: it links the solver "
        "libraries of the CasADi package. Writes the solver, an example program with a --bench "
        "mode, the scenario's request and a Makefile.",
    )
    _add_scenario_flags(p, backend_flag=False)
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument(
        "--solver",
        dest="ocp_solver",
        default="fatrop",
        help="structured solver: fatrop (default) or sqp-hpipm",
    )
    p.add_argument(
        "--step", type=float, default=0.02, help="step of the discretised NLP, s (default 0.02)"
    )
    p.add_argument(
        "--build",
        action="store_true",
        help="also build it, solve the request in C, check the answer against the Python "
        "solver and time it inside C",
    )
    p.set_defaults(func=_cmd_export_ocp)

    p = sub.add_parser(
        "experiment",
        help="reproduce one of the paper's experiments (table, plot, comparison)",
        description="Run a reproduction of the paper's experiments and write NAME.csv (the "
        "table), NAME.md (our numbers beside the paper's, with trial counts and confidence "
        "intervals) and NAME.png into --out. Results depend only on --seed, whatever the "
        "executor.",
    )
    p.add_argument(
        "name", choices=EXPERIMENT_NAMES, metavar="NAME", help=", ".join(EXPERIMENT_NAMES)
    )
    p.add_argument("--out", type=Path, required=True, help="output folder")
    p.add_argument("--quick", action="store_true", help="a small grid and few trials (seconds)")
    p.add_argument("--trials", type=_positive_int, help="trials per cell (default per experiment)")
    p.add_argument("--seed", type=int, default=0, help="seed all randomness derives from")
    p.add_argument(
        "--workers", type=_positive_int, help="local processes (default: the CPUs available)"
    )
    p.add_argument(
        "--scheduler",
        help="run on a Dask cluster instead: its scheduler address, e.g. tcp://host:8786 "
        "(needs pip install 'avp-opt[dask]')",
    )
    p.set_defaults(func=_cmd_experiment)
    return parser


def _cmd_experiment(args: argparse.Namespace) -> int:
    executor = make_executor(scheduler=args.scheduler, workers=args.workers)
    config = RunConfig(quick=args.quick, trials=args.trials, seed=args.seed, executor=executor)
    out = run_experiment(args.name, config)
    for kind, path in write_outputs(out, args.out).items():
        print(f"wrote {kind:4s} {path}")
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from e
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from e
    if not (value > 0.0 and value < float("inf")):
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _add_scenario_flags(
    p: argparse.ArgumentParser, backend_flag: bool = True, motion: bool = False
) -> None:
    """The flags shared by ``plan`` and ``simulate``: the scenario and the planner settings
    (``export`` has its own ``--solver``, for the C library, hence ``backend_flag``); ``motion``
    adds the pad's motion (``plan``, ``simulate`` and ``export``, whose C library takes the
    pad velocity at run time: the flag sets its example request's)."""
    p.add_argument("--scenario", type=Path, help="scenario TOML file (shared/conventions.md)")
    if motion:
        p.add_argument(
            "--pad-velocity",
            metavar="VX,VY,VZ",
            help="velocity of a moving pad, m/s, world frame, constant (default 0,0,0; "
            "overrides the scenario file's target.velocity)",
        )
        p.add_argument(
            "--pad-yaw-rate",
            type=float,
            metavar="DEG_S",
            help="rotation rate of the pad about its normal, deg/s (default 0)",
        )
    p.add_argument(
        "--distance", type=float, help="horizontal distance start to pad along the approach, m"
    )
    p.add_argument("--incline", type=float, help="pad inclination, deg (0 = floor, 90 = wall)")
    p.add_argument("--lateral", type=float, help="sideways offset of the pad, m (+ = left)")
    p.add_argument("--height", type=float, help="height of the pad above the start, m")
    p.add_argument("--azimuth", type=float, help="approach azimuth phi, deg (default 0: along +x)")
    p.add_argument(
        "--v-in",
        type=_velocity,
        default=argparse.SUPPRESS,
        help="speed into the pad at touchdown, m/s, or 'free' (default 0.3)",
    )
    p.add_argument(
        "--v-slope",
        type=_velocity,
        default=argparse.SUPPRESS,
        help="up-slope velocity at touchdown, m/s, or 'free' (default -2.0)",
    )
    p.add_argument("--duration", type=float, help="initial total duration, s (default: guess)")
    p.add_argument("--segments", type=int, help="number of polynomial segments (default 2)")
    p.add_argument("--degree", type=int, help="polynomial degree per segment (default 9)")
    p.add_argument(
        "--cost-derivative", type=int, help="minimised derivative: 4 snap (default), 3 jerk"
    )
    if backend_flag:
        p.add_argument(
            "--solver",
            help=f"QP backend (default {DEFAULT_SOLVER}; planner.fallback, default "
            f"{', '.join(DEFAULT_FALLBACK)}, takes over when its answer cannot be used): "
            + "; ".join(f"{b.name}: {b.description}" for b in BACKENDS.values()),
        )
    p.add_argument(
        "--fov",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="plan perception-aware: keep the tag in the camera's view (default on; the method "
        "is --fov-method)",
    )
    p.add_argument(
        "--fov-method",
        choices=("passes", "scp", "look-at"),
        help="scp (default): the cone as an L1 penalty at dense points, SCvx to a stationary "
        "point; passes: the paper's linearised rows at n_p points (what the C export does); "
        "look-at: the FoV-free path, yaw tracking the bearing to the pad (a baseline)",
    )
    p.add_argument(
        "--fov-weight",
        type=float,
        help="scp: weight of the view deficit, per m s on the FoV-free-scaled snap (default 20)",
    )
    p.add_argument(
        "--fov-view",
        choices=("image", "cone"),
        help="scp: keep the tag's bounding sphere in the image's inscribed cone (default) or "
        "the pad centre in the paper's cone",
    )
    p.add_argument("--fov-points", type=int, help="number n_p of FoV points (default 8)")
    p.add_argument(
        "--fov-passes", type=int, help="sequential FoV re-linearisations K (default 1, the paper)"
    )
    p.add_argument(
        "--fov-policy",
        choices=("progressive", "strict"),
        help="strict: h_lin >= 0 at every point (the paper); progressive (default): points out "
        f"of view must raise their linearised margin by {PROGRESS_SHARE:g} times the most the "
        "trust region allows",
    )
    p.add_argument(
        "--fov-fallback",
        choices=("drop-conflicting", "drop-relaxed", "drop-all"),
        help="when FoV rows are infeasible: drop the points of an irreducible conflict "
        "(the planner's default), those the first elastic LP relaxes (one LP; the default of "
        "simulate's replanning loop), or all (paper)",
    )


# the same tuples as avp_opt.avp.settings (tested): not imported, so that ``--help`` does not load
# the simulator and OpenCV
MODES = ("avp", "oneshot")
DETECTION_MODES = ("rendered", "analytic")

_FLAG_TARGET = ("distance", "incline", "lateral", "height", "azimuth")


def _three_numbers(flag: str, text: str, unit: str) -> tuple[float, float, float]:
    """``"1,0,-0.5"`` as three floats, or a ScenarioError naming the flag."""
    parts = [p.strip() for p in str(text).split(",")]
    try:
        values = [float(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 3:
        raise ScenarioError(
            f"{flag} takes three comma-separated numbers in {unit} (e.g. 0,1,0), got {text!r}"
        )
    return (values[0], values[1], values[2])


def _scenario_from_args(args: argparse.Namespace) -> Scenario:
    flags = {k: getattr(args, k) for k in _FLAG_TARGET if getattr(args, k) is not None}
    if args.scenario is not None:
        if flags:
            raise ScenarioError(
                "give either --scenario or the placement flags "
                f"({', '.join('--' + k for k in flags)}), not both"
            )
        scenario = load_scenario(args.scenario)
    else:
        scenario = scenario_from_flags(
            distance=flags.get("distance", 3.5),
            incline_deg=flags.get("incline", 90.0),
            lateral=flags.get("lateral", 0.0),
            height=flags.get("height", 0.0),
            azimuth_deg=flags.get("azimuth", 0.0),
        )
    target = scenario.target
    if getattr(args, "pad_velocity", None) is not None:
        velocity = _three_numbers("--pad-velocity", args.pad_velocity, "m/s")
        target = dataclasses.replace(target, velocity=velocity)
    if getattr(args, "pad_yaw_rate", None) is not None:
        target = dataclasses.replace(target, yaw_rate_deg=float(args.pad_yaw_rate))
    if target is not scenario.target:
        scenario = scenario.replace(target=target)
    perch = scenario.perch
    perch_changes = {k: getattr(args, k) for k in ("v_in", "v_slope") if hasattr(args, k)}
    if perch_changes:
        perch = Perch(**{**perch.__dict__, **perch_changes})
    planner = scenario.planner
    changes = {
        key: getattr(args, attr)
        for key, attr in (
            ("duration", "duration"),
            ("segments", "segments"),
            ("degree", "degree"),
            ("cost_derivative", "cost_derivative"),
            ("solver", "solver"),
            ("fov", "fov"),
            ("fov_method", "fov_method"),
            ("fov_weight", "fov_weight"),
            ("fov_view", "fov_view"),
            ("fov_points", "fov_points"),
            ("fov_passes", "fov_passes"),
            ("fov_policy", "fov_policy"),
            ("fov_fallback", "fov_fallback"),
        )
        if getattr(args, attr, None) is not None
    }
    if changes:
        planner = PlannerSettings(**{**planner.__dict__, **changes})
    return scenario.replace(perch=perch, planner=planner)


def _cmd_plan(args: argparse.Namespace) -> int:
    scenario = _scenario_from_args(args)
    result = plan(scenario)
    result.trajectory.save(args.out)
    print(summary(result))
    print(f"  wrote           {args.out}")
    if args.plot is not None:
        plot_trajectory(result.trajectory, scenario, args.plot)
        print(f"  wrote           {args.plot}")
    return 0


def _cmd_simulate(args: argparse.Namespace) -> int:
    scenario = _scenario_from_args(args)
    extra: dict[str, object] = {}
    if args.latency is not None:
        extra["latency_floor_s"] = args.latency
    noise = NOISE_MODELS[args.noise_model]
    if args.noise is not None:
        noise = noise.times(args.noise)
    if args.drift:
        noise = dataclasses.replace(noise, drift_rate=args.drift)
    extra["noise"] = noise
    extra["noise_in"] = args.noise_in
    extra["flight_limits"] = args.flight_limits
    extra["pad_motion"] = args.pad_motion
    if args.hover is not None:
        extra["oneshot_hover_s"] = args.hover
    if getattr(args, "solver", None):  # the loop's backend (AvpSettings.solver wins otherwise)
        extra["solver"] = args.solver
    if getattr(args, "fov_fallback", None):  # likewise (AvpSettings.fov_fallback wins otherwise)
        extra["fov_fallback"] = args.fov_fallback
    settings = AvpSettings(
        mode=args.mode,
        detection=args.detection,
        measured_latency=args.measured_latency,
        **extra,  # type: ignore[arg-type]
    )
    result = run_episode(scenario, settings, seed=args.seed)
    print(result.table())
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result.as_dict(log=True), indent=2) + "\n")
        print(f"  wrote              {args.json}")
    if args.plots is not None:
        flown = flight_scenario(scenario) if settings.flight_limits else scenario  # its limits
        for path in plot_episode(result, flown, args.plots):
            print(f"  wrote              {path}")
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    scenario = load_scenario(args.scenario) if args.scenario is not None else None
    item = load_view_source(args.file)
    out = write_view(item, args.out, scenario)
    what = "trajectory" if isinstance(item, Trajectory) else "episode"
    print(f"avp-opt view: {what} {args.file}")
    print(f"  wrote              {out}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    scenario = _scenario_from_args(args)
    settings = CompareSettings.quick() if args.quick else CompareSettings()
    changes: dict[str, object] = {}
    if args.repeats is not None:
        changes["repeats"] = args.repeats
    if args.step:
        changes["steps"] = tuple(args.step)
    if args.no_fine:
        changes["fine_step"] = None
    settings = dataclasses.replace(settings, **changes)  # type: ignore[arg-type]
    with tqdm(total=None, desc="compare", unit="stage", disable=None, leave=False) as bar:

        def progress(message: str) -> None:
            bar.set_postfix_str(message)
            bar.update(1)

        report = run_compare(scenario, settings, progress)
    files = write_report(report, args.out)
    print(files["md"].read_text(encoding="utf-8").split("\n## FoV points")[0].rstrip())
    for path in files.values():
        print(f"wrote {path}")
    return 0


def _cmd_export_ocp(args: argparse.Namespace) -> int:
    scenario = _scenario_from_args(args)
    ex = export_ocp(scenario, args.out, solver=args.ocp_solver, step=args.step)
    print(
        f"avp-opt export-ocp ({ex.solver}): {ex.stages} stages of {1e3 * ex.step_s:g} ms over "
        f"{ex.duration_s:.3f} s, {ex.variables} variables, {ex.rows} rows"
    )
    for name in ex.files:
        print(f"  wrote              {ex.directory / name}")
    if args.build:
        build_ocp(ex.directory)
        check = check_ocp_export(ex)
        print(f"  built              {ex.directory / 'libavp_ocp.so'}")
        print(
            f"  C answer           return code {check.answer.status}, violation "
            f"{check.violation:.1e}, KKT {check.kkt:.1e}, "
            f"|x_C - x_Python| {check.difference:.1e}, cost {check.cost:.6g}"
        )
        bench = bench_ocp(ex.directory, 10)
        print(
            f"  C solve            median {bench.median_ms:.2f} ms, p99 {bench.p99_ms:.2f} ms "
            f"(10 runs); Python {1e3 * check.python_time_s:.2f} ms"
        )
    return 0


def _cmd_export(args: argparse.Namespace) -> int:
    scenario = _scenario_from_args(args)
    result = export_c(scenario, args.out, solver=args.c_solver, formulation=args.formulation)
    lay = result.layout
    print(
        f"avp-opt export ({args.formulation}): degree {lay.degree}, {lay.segments} segments, "
        f"{lay.coeffs} variables, "
        f"{result.rows} rows ({result.equality_rows} equalities), {lay.fov_points} FoV points "
        f"(fallback drop-all), {lay.max_extensions} time extensions"
    )
    for name in result.files:
        print(f"  wrote              {result.directory / name}")
    if args.build:
        build_c(result.directory)
        run = subprocess.run(
            ["./avp_example", "example_input.txt"],
            cwd=result.directory,
            capture_output=True,
            text=True,
        )
        print(f"  built              {result.directory / 'libavp_replan.so'}")
        print("  example            " + " | ".join(run.stdout.splitlines()[:6]))
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``avp-opt`` console script; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(None if argv is None else list(argv))
    except SystemExit as e:  # --help, --version, or a usage error already printed as one line
        return int(e.code or 0)
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="avp-opt: %(message)s",
    )
    try:
        return int(args.func(args))
    except AvpError as e:
        code = _exit_code(e)
        print(f"avp-opt: error: {e}", file=sys.stderr)
        return code
    except OSError as e:
        print(f"avp-opt: error: {e}", file=sys.stderr)
        return 2


def _exit_code(e: AvpError) -> int:
    for cls in type(e).__mro__:
        if cls in EXIT_CODES:
            return EXIT_CODES[cls]
    return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
