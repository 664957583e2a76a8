"""``benchmarks/replan.py`` in its quick mode writes the document ``make bench`` promises."""

from __future__ import annotations

import json
import shutil

import pytest

from benchmarks import replan


def test_quick_replan_benchmark_writes_every_figure(tmp_path, capsys) -> None:
    out = tmp_path / "latest.json"
    argv = ["--quick", "--json", str(out), "--backend", "daqp", "--backend", "proxsuite"]
    assert replan.main(argv) == 0
    doc = json.loads(out.read_text())
    assert "CPUs" in doc["machine"] and "Python" in doc["machine"]
    paths = {"daqp", "proxsuite", "cvxpy", "sqp"}
    if shutil.which("cc") and shutil.which("make"):
        paths |= {"c", "c_sqp", "c_from_python"}
    assert paths <= set(doc["replan"])
    cvx = doc["replan"]["cvxpy"]["median_ms"]
    for key, v in doc["replan"].items():
        assert 0.0 < v["median_ms"] <= v["p99_ms"], key
        assert v["vs_cvxpy"] == pytest.approx(cvx / v["median_ms"]), key
        assert v["runs"] >= 1
    for key in ("daqp", "proxsuite", "sqp", *(("c_from_python",) if "c" in paths else ())):
        assert doc["replan"][key]["status"] == "solved", key
    for key in ("daqp", "proxsuite"):
        assert 0 < doc["replan"][key]["fov_points_kept"] <= 8, key
        other = doc["replan_perturbed"][key]
        assert other["status"] == "solved" and 0 < other["fov_points_kept"] <= 8, key
        assert other["vs_cvxpy"] == pytest.approx(cvx / other["median_ms"]), key
    assert doc["replan"]["cvxpy"]["status"] in ("optimal", "optimal_inaccurate")
    assert doc["qp_size"] == {"variables": 80, "rows": doc["qp_size"]["rows"]}
    assert doc["fastest_backend"] in ("daqp", "proxsuite")
    for which, parts in doc["breakdown_ms"].items():
        assert {"whole step", "plan()", "QP build", "thrust check (GBC)"} <= set(parts), which
        assert all(v > 0.0 for v in parts.values()), which
        # the elastic LP is timed exactly when that step had a FoV conflict
        kept = doc["replan" if which == "nominal" else "replan_perturbed"]
        conflict = kept[doc["fastest_backend"]]["fov_points_kept"] < 8
        assert ("elastic LP (the FoV conflict)" in parts) == conflict, which
    for backend, ep in doc["episode"].items():
        assert ep["steps"] > 10 and ep["fov_conflicts"] + ep["failed"] <= ep["steps"], backend
        assert ep["median_ms"] <= ep["p99_ms"] <= ep["max_ms"] + 1e-9
    rows = doc["scaling"]["rows"]
    cfg = replan.QUICK
    assert len(rows) == len(cfg.segments) + len(cfg.fov_points) + len(cfg.degrees)
    for r in rows:
        assert r["status"] == "solved", r
        seg = r["value"] if r["parameter"] == "segments" else 2
        deg = r["value"] if r["parameter"] == "degree" else 9
        assert r["variables"] == seg * 4 * (deg + 1)  # x, y, z, yaw per segment
    fov = {r["value"]: r for r in rows if r["parameter"] == "fov_points"}
    assert fov[8]["rows"] > fov[0]["rows"]  # a cone row and seven trust rows per kept point
    assert (tmp_path / "latest_scaling.png").stat().st_size > 1000
    assert "| FoV points |" in (tmp_path / "latest_scaling.md").read_text()
    printed = capsys.readouterr().out
    assert "vs cvxpy" in printed and "episode" in printed
