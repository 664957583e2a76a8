"""The structured SQP as generated C (``avp-opt export-ocp``).

A separate export target from :mod:`.export`, whose QP library needs only libc and libm: this one
is CasADi's code generation of the solver of the discretised NLP
(:func:`~avp_opt.formulations.nlp.build_discrete_nlp`, in stage order), and it links the solver
libraries that CasADi ships with its Python package:

* ``fatrop``: CasADi's fatrop interface (an interior-point OCP solver; ``libfatrop``, C++) and
  BLASFEO;
* ``sqp-hpipm``: CasADi's ``sqpmethod`` with HPIPM (the QP solver inside ACADOS; ``libhpipm``)
  and BLASFEO, the Lagrangian Hessian convexified by eigen-clipping.

The directory holds ``avp_ocp.c/.h`` (the generated solver, one C function named
``AVP_OCP_NAME`` with ``nlpsol``'s inputs ``x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0`` and
outputs ``x, f, g, lam_x, lam_g, lam_p``), ``avp_ocp_config.h`` (its name and sizes),
``ocp_example.c`` (reads a request, solves, prints the answer; ``--bench N`` times the solve
inside C), ``ocp_request.txt`` (this scenario's request: the QP plan's setpoints as ``x0`` and the
problem's bounds), a ``Makefile`` (``CASADI`` is the CasADi package directory found at export,
whose ``include/`` has the headers) and a ``README.md``.

What is a run-time input and what is fixed at export: the start state, the touchdown position,
acceleration and yaw and the attitude window are variable bounds, read at run time with the
initial guess. The grid (duration and step), the tag position and the pad's axes (in the FoV and
impact-velocity rows), the FoV nodes and their targets, the vehicle and the camera are constants
of the generated code: a new pad estimate needs a new export. The QP library of
:mod:`.export` takes all of them at run time; this target is the reference that times the
paper's SQP comparison in C, not a replanner.

:func:`run_ocp_example` runs the example program and reads its answer, :func:`bench_ocp` times
it; ``tests/test_ocp_export.py`` checks the answer against
:class:`~avp_opt.formulations.nlp.NLPSolver` on the same problem.
"""

from __future__ import annotations

import dataclasses
import math
import re
import subprocess
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from ..errors import CodegenError, ScenarioError
from ..formulations.nlp import NLPProblem, build_discrete_nlp, make_nlp_solver
from ..formulations.nlp.problem import constraint_violation, nlp_kkt_residuals
from ..formulations.nlp.solve import OCP_SOLVERS
from ..planner import PlanResult, plan
from ..scenario import Scenario
from ..solvers import DEFAULT_SOLVER
from .export import ExampleBench, bench_example, run_make

__all__ = [
    "DEFAULT_TOL",
    "OCP_EXPORT_SOLVERS",
    "OCPAnswer",
    "OCPCheck",
    "OCPExport",
    "bench_ocp",
    "blasfeo_target",
    "build_ocp",
    "casadi_directory",
    "check_ocp_export",
    "export_ocp",
    "run_ocp_example",
]

OCP_EXPORT_SOLVERS = OCP_SOLVERS
"""Solvers this target generates: the structure-exploiting ones of
:data:`~avp_opt.formulations.nlp.solve.OCP_SOLVERS`."""

DEFAULT_TOL = {"fatrop": 1e-8, "sqp-hpipm": 1e-7}
"""Default tolerance per solver. sqpmethod over HPIPM converges only linearly here (the
eigen-clipped Hessian), and near the 3.5 m wall's optimum at 50 ms steps HPIPM fails its QP
before the dual residual reaches 1e-8 (CasADi then reports no status, and the generated C
returns its start). At 1e-7 it stops before that: the C answer's KKT residual, recomputed, is
8e-8 (fatrop's at 1e-8: 2e-7; measured on the 3.5 m wall)."""

_LIBRARIES = {"fatrop": "-lfatrop -lblasfeo", "sqp-hpipm": "-lhpipm -lblasfeo"}


@dataclass(frozen=True)
class OCPExport:
    """What :func:`export_ocp` wrote: the directory, the solver, the generated function's C
    name, the grid (step and duration, s; stages), the problem's sizes, the files, the problem
    itself with the request's start ``x0`` and the solver's iteration limit and tolerance (for
    checks against the Python solver)."""

    directory: Path
    solver: str
    symbol: str
    step_s: float
    duration_s: float
    files: tuple[str, ...]
    problem: NLPProblem
    x0: np.ndarray
    max_iter: int
    tol: float

    @property
    def stages(self) -> int:
        """The horizon ``K`` of the discretised NLP."""
        return int(self.problem.stages or 0)

    @property
    def variables(self) -> int:
        """Decision variables of the NLP."""
        return self.problem.n

    @property
    def rows(self) -> int:
        """Constraint rows of the NLP."""
        return self.problem.m


@dataclass(frozen=True)
class OCPAnswer:
    """One solve by the generated code: its return code, objective (the NLP's scaled ``f``),
    primal point and multipliers (CasADi's convention). The return code is nonzero when a
    function evaluation or (sqpmethod) a QP failed, and the answer is then not an iterate
    (zeros); a fatrop that stopped without converging returns 0: the answer's KKT residuals
    (:func:`~avp_opt.formulations.nlp.problem.nlp_kkt_residuals`) and constraint violation tell
    that."""

    status: int
    objective: float
    x: np.ndarray
    lam_g: np.ndarray
    lam_x: np.ndarray


def casadi_directory() -> Path:
    """The installed CasADi package directory (its ``include/`` and the solver libraries)."""
    return Path(ca.__file__).resolve().parent


def blasfeo_target() -> str:
    """The target CasADi's BLASFEO was built for (``GENERIC``, ``X64_INTEL_HASWELL``, ...), read
    from its ``blasfeo_target.h``; ``"unknown"`` without the header. ``GENERIC`` means plain C
    kernels: what fatrop's and HPIPM's factorisations run on, here and in the generated C."""
    header = casadi_directory() / "include" / "blasfeo_target.h"
    try:
        text = header.read_text()
    except OSError:
        return "unknown"
    for line in text.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0] == "#define" and parts[1].startswith("TARGET_"):
            name = parts[1].removeprefix("TARGET_")
            if not name.startswith("NEED_"):
                return name
    return "unknown"


def _request_text(problem: NLPProblem, x0: np.ndarray) -> str:
    def line(name: str, values: np.ndarray) -> str:
        return name + " " + " ".join(repr(float(v)) for v in np.asarray(values, float).ravel())

    return (
        "\n".join(
            [
                f"# avp-opt export-ocp request: {problem.n} variables, {problem.m} rows",
                line("x0", x0),
                line("lbx", problem.lbx),
                line("ubx", problem.ubx),
                line("lbg", problem.lbg),
                line("ubg", problem.ubg),
            ]
        )
        + "\n"
    )


def _makefile(solver: str) -> str:
    cas = casadi_directory()
    return f"""# avp-opt export-ocp ({solver}): the generated solver and its example.
# CASADI is the CasADi package whose headers (include/) and libraries this code links.
CASADI ?= {cas}
CC ?= cc
CFLAGS ?= -O2 -fPIC
LIBS = -L$(CASADI) {_LIBRARIES[solver]} -Wl,-rpath,$(CASADI) -lm

all: libavp_ocp.so ocp_example

# the generated solver is large (its Lagrangian Hessian is expanded): compiled once
avp_ocp.o: avp_ocp.c avp_ocp.h
\t$(CC) $(CFLAGS) -I$(CASADI)/include -c avp_ocp.c -o $@

libavp_ocp.so: avp_ocp.o
\t$(CC) -shared avp_ocp.o -o $@ $(LIBS)

ocp_example: ocp_example.c avp_ocp.o avp_ocp_config.h
\t$(CC) $(CFLAGS) -I$(CASADI)/include ocp_example.c avp_ocp.o -o $@ $(LIBS)

clean:
\trm -f avp_ocp.o libavp_ocp.so ocp_example
"""


def _readme(ex: OCPExport) -> str:
    return f"""# avp-opt structured SQP ({ex.solver}), generated C

The discretised perching NLP ({ex.stages} stages of about {1e3 * ex.step_s:g} ms over
{ex.duration_s:.3f} s; {ex.variables} variables, {ex.rows} rows) and its solver, generated by
CasADi {ca.CasadiMeta.version()}. It links {_LIBRARIES[ex.solver]} from the CasADi package
(`make CASADI=/path/to/casadi` to use another).

    make
    ./ocp_example ocp_request.txt            # one solve: status, objective, x, lam_g, lam_x
    ./ocp_example ocp_request.txt --bench 20 # median and p99 of the solve, us

The C function is `{ex.symbol}(arg, res, iw, w, mem)` (avp_ocp.h), with CasADi's nlpsol inputs
x0, p, lbx, ubx, lbg, ubg, lam_x0, lam_g0 and outputs x, f, g, lam_x, lam_g, lam_p. The start
state, touchdown position, acceleration, yaw and attitude window are bounds, given at run time;
the grid, the tag position and the pad's axes are fixed by this export.
"""


_HPIPM_MODE = re.compile(r"^(\s*)(\w+)\.hpipm_options\.mode = (\d+);$", re.M)


def _default_hpipm_options(path: Path) -> None:
    """Start the generated HPIPM options from HPIPM's defaults for their mode
    (``d_ocp_qp_ipm_arg_set_default``), as CasADi's own HPIPM interface does before it sets the
    options it knows. CasADi 3.8's generated C assigns those options one by one into a struct on
    the stack and leaves the fields it does not know (``t0_init``, ``lam0_min``, ``t0_min``,
    ``dual_gap_max``, ``update_fact_exit``) uninitialised: HPIPM's initialisation then reads
    whatever the stack held (valgrind: "conditional jump depends on uninitialised value(s)" in
    ``d_ocp_qp_init_var``), and the same export answered correctly at ``-O0`` and ``-O2`` and
    with an infeasible point and status 0 at ``-O1`` (gcc 12, 3.5 m wall, 50 ms)."""
    text = path.read_text()
    mode = _HPIPM_MODE.search(text)
    first = re.search(r"^\s*\w+\.hpipm_options\.\w+ = ", text, re.M)
    if mode is None or first is None:
        raise CodegenError(
            f"{path.name}: no HPIPM options found in CasADi's generated code (has its HPIPM "
            "code generation changed?)"
        )
    indent, owner, number = mode.group(1), mode.group(2), mode.group(3)
    line = (
        f"{indent}d_ocp_qp_ipm_arg_set_default((enum hpipm_mode) {number}, "
        f"&{owner}.hpipm_options);  /* avp-opt: the fields CasADi leaves unset */\n"
    )
    path.write_text(text[: first.start()] + line + text[first.start() :])


def export_ocp(
    scenario: Scenario,
    out: str | Path,
    *,
    solver: str = "fatrop",
    step: float = 0.02,
    result: PlanResult | None = None,
    max_iter: int = 200,
    tol: float | None = None,
) -> OCPExport:
    """Generate the structured SQP of ``scenario``'s discretised NLP at ``step`` (s) into ``out``.

    The NLP is the one ``avp-opt compare`` solves: the QP plan's duration, its FoV points and
    targets at the nearest nodes (``result``, default :func:`~avp_opt.planner.plan` with the
    paper's FoV passes), started from the plan's setpoints (the request's ``x0``).

    ``tol`` is the solver's primal and dual tolerance, default :data:`DEFAULT_TOL` of the
    solver.

    Raises
    ------
    CodegenError
        ``solver`` is not one of :data:`OCP_EXPORT_SOLVERS`, or CasADi cannot generate it.
    ScenarioError
        A step that is not a positive number, or a moving pad (the NLP's touchdown point and
        axes are constants of this export; refused before the plan is made).
    """
    scenario.require_static_pad()
    if solver not in OCP_EXPORT_SOLVERS:
        raise CodegenError(
            f"unknown structured solver {solver!r}: choose one of {', '.join(OCP_EXPORT_SOLVERS)}"
        )
    if not (math.isfinite(step) and step > 0):
        raise ScenarioError(f"the step must be a positive number of seconds, got {step}")
    if result is None:
        settings = dataclasses.replace(scenario.planner, fov_method="passes")
        scenario = scenario.replace(planner=settings)
        result = plan(scenario, DEFAULT_SOLVER)
    tol = DEFAULT_TOL[solver] if tol is None else tol
    total, frac, targets = result.nlp_fov_rows()
    problem = build_discrete_nlp(scenario, total, step, fov_points=frac, fov_targets=targets)
    x0 = problem.x_from_trajectory(result.trajectory)
    nlp_solver = make_nlp_solver(problem, solver, max_iter=max_iter, tol=tol)
    function = nlp_solver.function
    directory = Path(out)
    directory.mkdir(parents=True, exist_ok=True)
    try:
        gen = ca.CodeGenerator("avp_ocp.c", {"with_header": True})
        gen.add(function)
        gen.generate(str(directory) + "/")
    except RuntimeError as e:
        raise CodegenError(f"CasADi cannot generate {solver}: {str(e).strip()[-300:]}") from e
    if solver == "sqp-hpipm":
        _default_hpipm_options(directory / "avp_ocp.c")
    symbol = function.name()
    config = "\n".join(
        [
            "/* avp-opt export-ocp: the generated solver's name and sizes */",
            "#ifndef AVP_OCP_CONFIG_H",
            "#define AVP_OCP_CONFIG_H",
            f"#define AVP_OCP_NAME {symbol}",
            f"#define AVP_OCP_N {problem.n}",
            f"#define AVP_OCP_M {problem.m}",
            f"#define AVP_OCP_STAGES {problem.stages}",
            f"#define AVP_OCP_SZ_ARG {symbol}_SZ_ARG",
            f"#define AVP_OCP_SZ_RES {symbol}_SZ_RES",
            f"#define AVP_OCP_SZ_IW {symbol}_SZ_IW",
            f"#define AVP_OCP_SZ_W {symbol}_SZ_W",
            "#endif",
            "",
        ]
    )
    (directory / "avp_ocp_config.h").write_text(config)
    example = resources.files("avp_opt.codegen.c").joinpath("ocp_example.c").read_text()
    (directory / "ocp_example.c").write_text(example)
    (directory / "ocp_request.txt").write_text(_request_text(problem, x0))
    (directory / "Makefile").write_text(_makefile(solver))
    ex = OCPExport(
        directory=directory,
        solver=solver,
        symbol=symbol,
        step_s=step,
        duration_s=total,
        files=(
            "avp_ocp.c",
            "avp_ocp.h",
            "avp_ocp_config.h",
            "ocp_example.c",
            "ocp_request.txt",
            "Makefile",
            "README.md",
        ),
        problem=problem,
        x0=x0,
        max_iter=max_iter,
        tol=tol,
    )
    (directory / "README.md").write_text(_readme(ex))
    return ex


def build_ocp(directory: str | Path, cc: str | None = None, cflags: str = "-O2") -> Path:
    """Run ``make`` in an exported directory with the optimisation flags ``cflags``; returns
    the shared library's path. The generated solver is one large file (1.3 MB at 50 ms steps:
    18 s at ``-O2``, 12 s at ``-O1`` on a 2-core EPYC), compiled once.

    Raises
    ------
    CodegenError
        No C compiler or make, or the build failed (the compiler's message is included).
    """
    run_make(directory, cc, f"CFLAGS={cflags} -fPIC")
    return Path(directory) / "libavp_ocp.so"


def run_ocp_example(directory: str | Path, request: str = "ocp_request.txt") -> OCPAnswer:
    """Solve the request file once with the built example program.

    Raises
    ------
    CodegenError
        The program is missing, fails, or prints something else than its answer.
    """
    directory = Path(directory)
    try:
        proc = subprocess.run(
            ["./ocp_example", request], cwd=directory, capture_output=True, text=True
        )
    except OSError as e:
        raise CodegenError(f"cannot run {directory / 'ocp_example'}: {e}") from e
    fields = {}
    for row in proc.stdout.splitlines():
        name, _, values = row.partition(" ")
        fields[name] = values
    try:
        return OCPAnswer(
            status=int(fields["status"]),
            objective=float(fields["objective"]),
            x=np.array(fields["x"].split(), float),
            lam_g=np.array(fields["lam_g"].split(), float),
            lam_x=np.array(fields["lam_x"].split(), float),
        )
    except (KeyError, ValueError) as e:
        raise CodegenError(
            f"ocp_example failed (exit {proc.returncode}): "
            f"{(proc.stderr or proc.stdout).strip()[-300:]}"
        ) from e


def bench_ocp(directory: str | Path, runs: int) -> ExampleBench:
    """Time the built solver inside C over ``runs`` solves of the directory's request."""
    return bench_example(directory, "ocp_request.txt", runs, program="./ocp_example")


@dataclass(frozen=True)
class OCPCheck:
    """The built library's answer checked against the Python solver on the same problem and
    start: the C answer's largest constraint violation (rows' units) and KKT residual
    (recomputed from the problem), ``max |x_C - x_Python|``, the snap cost of the C answer
    (eq. "cost integral", m^2 s^-7), the Python solver's status and its solve time (s)."""

    answer: OCPAnswer
    violation: float
    kkt: float
    difference: float
    cost: float
    python_status: str
    python_time_s: float


def check_ocp_export(ex: OCPExport) -> OCPCheck:
    """Solve ``ex``'s request with the built example program and with
    :class:`~avp_opt.formulations.nlp.NLPSolver` (same solver, options and start), and compare.

    Raises
    ------
    CodegenError
        The example program is missing or fails (:func:`run_ocp_example`).
    """
    answer = run_ocp_example(ex.directory)
    p = ex.problem
    if answer.x.size != p.n or answer.lam_g.size != p.m:
        raise CodegenError(
            f"ocp_example answered {answer.x.size} variables and {answer.lam_g.size} rows, "
            f"the problem has {p.n} and {p.m}: is {ex.directory} this export's build?"
        )
    py = make_nlp_solver(p, ex.solver, max_iter=ex.max_iter, tol=ex.tol)(ex.x0)
    viol = constraint_violation(p, answer.x)
    return OCPCheck(
        answer=answer,
        violation=max(viol.values(), default=0.0),
        kkt=nlp_kkt_residuals(p, answer.x, answer.lam_g, answer.lam_x).max(),
        difference=float(np.max(np.abs(answer.x - py.x))),
        cost=p.snap_cost_of(answer.x),
        python_status=py.status.value,
        python_time_s=py.solve_time_s,
    )
