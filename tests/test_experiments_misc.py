"""The "localization" and "solver-timing" experiments (figure "target localization", table
"solving time"): frame errors recomputed independently, seeds, executors, files, CLI."""

from __future__ import annotations

import csv
import math
import shutil

import matplotlib
import numpy as np
import pytest
from scipy import stats

import avp_opt.cli
from avp_opt.experiments import LocalExecutor, RunConfig, write_outputs
from avp_opt.experiments import localization as loc
from avp_opt.experiments import solver_timing as st
from avp_opt.scenario import Scenario
from avp_opt.sim.apriltag_detector import RenderedDetector
from avp_opt.sim.tag_render import render_frame
from avp_opt.solvers import BACKENDS

matplotlib.use("Agg")

# Camera to body for an untilted camera (x right = -b2, y down = -b3, z forward = b1), written
# out here rather than taken from the camera model.
R_BODY_CAM = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@pytest.fixture(scope="module")
def loc_quick():
    return loc.run(RunConfig(quick=True, seed=11))


@pytest.fixture(scope="module")
def timing_quick():
    return st.run(RunConfig(quick=True))


def test_frame_error_recomputed_from_the_detectors_pose():
    spec = loc.CellSpec(inclination_deg=90.0, distance=3.5, tag_size=0.3, trials=3, seed=5)
    frames = loc.localise_cell(spec)
    assert all(f.detected for f in frames)
    sc = loc.cell_scenario(spec)
    s = np.asarray(Scenario().target.position)
    det = RenderedDetector(sc, None, blur=False)
    for f in frames:
        # the same frame, rendered and detected again from the stored pose and noise seed
        image = render_frame(
            det.camera, s, sc.pad, 0.3, f.x, f.R,
            rng=np.random.default_rng(f.noise_seed), noise_std=2.0, blur=False,
        )  # fmt: skip
        again = det.detect(image)
        assert again is not None
        np.testing.assert_allclose(np.ravel(again.pose_t), f.pose_t, atol=1e-12)
        R_wc = f.R @ R_BODY_CAM
        est = f.x + R_wc @ np.ravel(again.pose_t)  # camera at the body origin (offset 0)
        err = est - s
        los = (s - f.x) / np.linalg.norm(s - f.x)
        assert abs(np.linalg.norm(s - f.x) - 3.5) < 0.1
        assert f.position_error == pytest.approx(np.linalg.norm(err), rel=1e-9)
        assert f.axial_error == pytest.approx(err @ los, rel=1e-9, abs=1e-12)
        assert f.lateral_error == pytest.approx(np.linalg.norm(err - (err @ los) * los), rel=1e-9)
        normal = -(R_wc @ np.asarray(again.pose_R)[:, 2])  # the wall's normal is -e1
        assert f.normal_error == pytest.approx(math.acos(-normal[0]), abs=1e-9)


def test_error_grows_with_distance(loc_quick):
    rows = [r for r in loc_quick.rows if r["tag_size_m"] == 0.3]
    for incl in loc.INCLINATIONS_DEG:
        err = {
            r["distance_m"]: r["position_error_mm"] for r in rows if r["inclination_deg"] == incl
        }
        assert sorted(err) == list(loc.QUICK_DISTANCES)
        assert err[1.0] < err[3.5] < err[7.5]
        assert err[7.5] > 10.0 * err[1.0]
    for g in loc.growth(loc_quick.rows, 0.3).values():
        assert g.exponent > 1.0


def test_rows_are_means_with_intervals(loc_quick):
    for r in loc_quick.rows:
        assert r["frames"] == 6 and 0 <= r["detections"] <= 6
        if r["detections"] >= 2:
            assert r["position_ci_low_mm"] <= r["position_error_mm"] <= r["position_ci_high_mm"]
            # the norm of the error bounds its line-of-sight component
            assert abs(r["axial_error_mm"]) <= r["position_error_mm"] + 1e-12
    assert {c.quantity.split(",")[0] for c in loc_quick.comparisons} >= {
        "position error",
        "growth of the position error with distance",
    }


def test_same_seed_same_rows_whatever_the_executor():
    one = loc.run(RunConfig(quick=True, trials=2, seed=3, executor=LocalExecutor(1)))
    two = loc.run(RunConfig(quick=True, trials=2, seed=3, executor=LocalExecutor(2)))
    assert repr(one.rows) == repr(two.rows)
    other = loc.run(RunConfig(quick=True, trials=2, seed=4, executor=LocalExecutor(1)))
    assert repr(other.rows) != repr(one.rows)


def test_localization_cli_writes_three_files(tmp_path):
    assert avp_opt.cli.main(["experiment", "localization", "--quick", "--out", str(tmp_path)]) == 0
    for ext in ("csv", "md", "png"):
        assert (tmp_path / f"localization.{ext}").stat().st_size > 0
    with (tmp_path / "localization.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 3 * len(loc.QUICK_DISTANCES) + len(loc.ANCHOR_DISTANCES)
    assert 'figure "target localization"' in (tmp_path / "localization.md").read_text()


def test_median_interval_is_the_smallest_order_statistic_interval_at_95_percent():
    for n in (6, 20, 101, 500):
        x = np.arange(1.0, n + 1.0)
        lo, hi = st.median_ci(x)
        k = int(lo)  # x_(k) = k
        assert hi == n - k + 1
        coverage = 1.0 - 2.0 * stats.binom.cdf(k - 1, n, 0.5)
        tighter = 1.0 - 2.0 * stats.binom.cdf(k, n, 0.5)
        assert coverage >= 0.95 > tighter
    assert all(math.isnan(v) for v in st.median_ci([1.0, 2.0, 3.0]))


def test_timing_rows_name_every_backend(timing_quick):
    rows = timing_quick.rows
    for kind in ("qp", "planner"):
        assert {r["solver"] for r in rows if r["kind"] == kind} == set(BACKENDS)
    nlp = [r for r in rows if r["kind"].startswith("discrete-nlp")]
    assert {r["solver"] for r in nlp} == {"sqp-qrqp", "fatrop"}  # the quick mode's solvers
    assert all(r["status"] == "solved" for r in nlp)
    for r in rows:
        assert 0.0 < r["median_ms"] <= r["p99_ms"], r
        assert r["repeats"] >= 1
    costs = [r["snap_cost"] for r in rows if r["kind"] == "qp"]
    assert max(costs) - min(costs) <= 1e-4 * abs(min(costs))  # one problem, solved alike
    assert "machine" in timing_quick.settings


def test_timing_includes_the_c_library_when_a_compiler_is_present(timing_quick):
    if shutil.which("cc") is None:
        pytest.skip("no C compiler")
    (c,) = [r for r in timing_quick.rows if r["kind"] == "c-qp"]
    assert c["status"] == "solved" and c["repeats"] == st.TimingSpec.quick().c_runs
    qp = next(r for r in timing_quick.rows if r["kind"] == "qp" and r["solver"] == "proxsuite")
    assert c["snap_cost"] == pytest.approx(qp["snap_cost"], rel=1e-5)  # the same plan in C


def test_timing_quick_run_writes_three_files(timing_quick, tmp_path):
    paths = write_outputs(timing_quick, tmp_path)
    assert set(paths) == {"csv", "md", "png"} and all(p.stat().st_size > 0 for p in paths.values())
    with paths["csv"].open() as fh:
        assert len(list(csv.DictReader(fh))) == len(timing_quick.rows)
    text = paths["md"].read_text()
    assert 'table "solving time"' in text and "11 ms" in text
