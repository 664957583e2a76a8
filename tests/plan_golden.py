"""Stored decisions of :func:`avp_opt.planner.plan` on a fixed set of requests.

The redesign of issue 19 (one symbolic perching program) must not change what the planner
decides. This module holds the requests (distances 1.5 to 7.5 m, inclinations 0 to 90 deg,
lateral and height offsets, start yaw and velocity, FoV off, the paper's passes and the SCP
method) and what :func:`decisions` reads from a plan: the time extensions, the FoV points kept
or dropped and the conflict named, the backend that answered (the fallback taken), the SCP
iteration's status and steps, and the spline coefficients. ``tests/test_plan_golden.py``
plans each request again and compares with ``tests/data/plan_golden.json``.

Only requests whose decisions are well posed are stored: :func:`main` plans each request twice,
the second time with the start moved by :data:`PERTURB_M`, and keeps a request only when both
give the same decisions and coefficients within :data:`STABLE_REL`. A request that sits on a
decision boundary would flip on another CPU's round-off and say nothing about the code.

Regenerate (when a change of behaviour is intended, and say so in the commit)::

    python tests/plan_golden.py --write
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from avp_opt.errors import AvpError
from avp_opt.planner import plan
from avp_opt.scenario import PlannerSettings, Scenario, Start, scenario_from_flags

GOLDEN = Path(__file__).parent / "data" / "plan_golden.json"
PERTURB_M = 1e-9
"""Start displacement of the stability screen, m (a round-off difference is far smaller)."""
STABLE_REL = 1e-7
"""Largest relative coefficient change under that displacement for a request to be stored: a
request whose answer moves 100 times more than its start sits near a decision boundary."""
COEFF_REL = 1e-6
"""Relative coefficient agreement the test asks for (the backends' own agreement)."""
MIN_REQUESTS = 50


def requests() -> list[dict[str, Any]]:
    """The request set: a deterministic grid of keyword sets for :func:`build_scenario`."""
    rng = np.random.default_rng(19)
    out: list[dict[str, Any]] = []
    distances = (1.5, 2.5, 3.5, 5.0, 7.5)
    inclines = (0.0, 30.0, 60.0, 90.0)
    methods = ("off", "passes", "passes", "scp")
    k = 0
    for d in distances:
        for inc in inclines:
            for m in methods:
                # offsets, yaw and velocity drawn from a seeded generator: varied but fixed
                lateral = float(np.round(rng.uniform(-0.8, 0.8), 2)) if k % 3 else 0.0
                height = float(np.round(rng.uniform(-0.5, 0.5), 2)) if k % 4 == 1 else 0.0
                if inc < 45.0:  # a floor-like pad lies below the start
                    height -= 1.0
                yaw = float(np.round(rng.uniform(-30, 30), 1)) if k % 5 == 2 else 0.0
                vx = float(np.round(rng.uniform(0.0, 1.0), 2)) if k % 6 == 3 else 0.0
                out.append(
                    {
                        "distance": d,
                        "incline": inc,
                        "lateral": lateral,
                        "height": height,
                        "yaw_deg": yaw,
                        "velocity": [vx, 0.0, 0.0],
                        "fov": m,
                    }
                )
                k += 1
    return out


def build_scenario(req: dict[str, Any], shift: float = 0.0) -> Scenario:
    """The scenario of one request; ``shift`` moves the start along x, m."""
    base = scenario_from_flags(
        distance=req["distance"],
        incline_deg=req["incline"],
        lateral=req["lateral"],
        height=req["height"],
    )
    start = Start(
        position=(base.start.position[0] + shift, *base.start.position[1:]),
        velocity=tuple(req["velocity"]),
        yaw_deg=req["yaw_deg"],
    )
    method = req["fov"]
    planner = PlannerSettings(fov=False) if method == "off" else PlannerSettings(fov_method=method)
    return dataclasses.replace(base, start=start, planner=planner)


def decisions(req: dict[str, Any], shift: float = 0.0) -> dict[str, Any]:
    """What the planner decides for ``req`` (an error's type and first line when it refuses)."""
    try:
        res = plan(build_scenario(req, shift), diagnostics=False)
    except AvpError as e:
        return {"error": type(e).__name__, "message": str(e).splitlines()[0]}
    fov = res.fov
    scp = fov.scp or {}
    return {
        "extensions": int(res.extensions),
        "solver": res.solution.solver,
        "fov_method": fov.method if fov.requested else "off",
        "fov_passes": int(fov.passes),
        "fov_kept": [int(i) for i in fov.kept],
        "fov_dropped_all": bool(fov.dropped_all),
        "fov_conflict_groups": sorted(fov.conflict_groups),
        "scp": {
            key: scp[key]
            for key in ("status", "subproblems", "accepted")
            if key in scp and isinstance(scp[key], (int, str))
        },
        "durations": [float(x) for x in res.trajectory.durations],
        "coeffs": np.asarray(res.trajectory.coeffs, float).tolist(),
    }


def coeff_error(a: dict[str, Any], b: dict[str, Any]) -> float:
    """Largest coefficient difference of two decisions, relative to each (segment, axis)
    polynomial's largest coefficient (1 + that, so that a zero polynomial compares absolutely)."""
    ca, cb = np.asarray(a["coeffs"]), np.asarray(b["coeffs"])
    if ca.shape != cb.shape:
        return float("inf")
    scale = 1.0 + np.max(np.abs(cb), axis=-1, keepdims=True)
    err = float(np.max(np.abs(ca - cb) / scale))
    dur = float(np.max(np.abs(np.subtract(a["durations"], b["durations"]))))
    return max(err, dur)


def discrete(d: dict[str, Any]) -> dict[str, Any]:
    """The decisions without the coefficients and durations."""
    return {k: v for k, v in d.items() if k not in ("coeffs", "durations")}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help=f"write {GOLDEN.name}")
    args = ap.parse_args(argv)
    kept: list[dict[str, Any]] = []
    for i, req in enumerate(requests()):
        a = decisions(req)
        b = decisions(req, PERTURB_M)
        stable = discrete(a) == discrete(b) and ("error" in a or coeff_error(a, b) <= STABLE_REL)
        print(
            f"{i:3d} {req['fov']:6s} {req['distance']:4.1f} m {req['incline']:4.0f} deg "
            f"{'stable' if stable else 'UNSTABLE'} {discrete(a)}",
            file=sys.stderr,
        )
        if stable:
            kept.append({"request": req, "decisions": a})
    print(f"{len(kept)} stable requests of {len(requests())}", file=sys.stderr)
    if len(kept) < MIN_REQUESTS:
        print(f"fewer than {MIN_REQUESTS} stable requests; not written", file=sys.stderr)
        return 1
    if args.write:
        lines = ",\n".join(json.dumps(r, separators=(",", ":")) for r in kept)
        GOLDEN.write_text('{"requests":[\n' + lines + "\n]}\n")
        print(f"wrote {GOLDEN}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    raise SystemExit(main())
