"""Optional extras: the planner and the simulator's dynamics load no camera stack, and a missing
extra or backend package is a typed error that says what to install."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

import avp_opt.solvers as solvers
from avp_opt.errors import EXIT_CODES, MissingDependency, SolverNotFound
from avp_opt.extras import EXTRAS, extra_of, require
from avp_opt.scenario import scenario_from_flags
from avp_opt.sim.detection import make_detector


def _run(code: str) -> subprocess.CompletedProcess[str]:
    """``code`` in a fresh interpreter (``sys.modules`` as a user's process starts)."""
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, timeout=120
    )


def test_planner_dynamics_and_cli_import_no_camera_stack_or_cluster() -> None:
    out = _run(
        """
        import sys
        import avp_opt.sim.dynamics, avp_opt.planner, avp_opt.cli, avp_opt.avp, avp_opt.codegen
        extras = ("cv2", "pupil_apriltags", "dask", "distributed")
        print(sorted(m for m in extras if m in sys.modules))
        """
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_rendered_mode_without_the_camera_extra_names_the_extra() -> None:
    # cv2 made unimportable (None in sys.modules) as on a planner-only install
    out = _run(
        """
        import sys
        sys.modules["cv2"] = None
        from avp_opt.errors import MissingDependency
        from avp_opt.scenario import scenario_from_flags
        from avp_opt.sim.detection import make_detector
        make_detector(scenario_from_flags(), "analytic", 0)  # the analytic mode still works
        try:
            make_detector(scenario_from_flags(), "rendered", 0)
        except MissingDependency as e:
            print(e)
        """
    )
    assert out.returncode == 0, out.stderr
    assert "pip install 'avp-opt[camera]'" in out.stdout and "'cv2'" in out.stdout
    assert "analytic" in out.stdout


def test_simulate_without_the_camera_extra_is_one_line_and_exit_6() -> None:
    out = _run(
        """
        import sys
        sys.modules["pupil_apriltags"] = None
        from avp_opt.cli import main
        sys.exit(main(["simulate", "--distance", "3.5", "--mode", "avp", "--seed", "0"]))
        """
    )
    assert out.returncode == EXIT_CODES[MissingDependency] == 6
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "avp-opt[camera]" in lines[0] and "Traceback" not in out.stderr


def test_require_reraises_a_failure_that_is_not_a_missing_extra(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    assert extra_of("cv2.aruco") == "camera" and extra_of("numpy") is None
    assert all(mods for mods in EXTRAS.values())
    with pytest.raises(ModuleNotFoundError):  # a module of no extra: a bug, propagated
        require("avp_opt.no_such_module", "a test")
    monkeypatch.setitem(sys.modules, "cv2", None)
    for cached in ("avp_opt.sim.tag_render", "avp_opt.sim.apriltag_detector"):
        monkeypatch.delitem(sys.modules, cached, raising=False)
    with pytest.raises(MissingDependency, match=r"avp-opt\[camera\]"):
        require("avp_opt.sim.tag_render", "rendering")
    with pytest.raises(MissingDependency):
        make_detector(scenario_from_flags(), "rendered", 0)


def test_a_backend_whose_package_is_missing_says_what_to_install(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.setitem(sys.modules, "piqp", None)
    monkeypatch.delitem(sys.modules, "avp_opt.solvers.piqp_backend", raising=False)
    with pytest.raises(SolverNotFound, match="pip install piqp"):
        solvers.get_backend("piqp")
    assert "piqp" not in solvers.available_backends()
    assert "daqp" in solvers.available_backends()


def test_a_backend_module_that_is_broken_is_not_reported_as_missing(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    def broken(name: str) -> object:
        raise ModuleNotFoundError(f"No module named '{name}.helper'", name=f"{name}.helper")

    monkeypatch.setattr(solvers.importlib, "import_module", broken)
    with pytest.raises(ModuleNotFoundError):
        solvers.get_backend("daqp")


def test_an_analytic_episode_runs_without_the_camera_extra() -> None:
    out = _run(
        """
        import sys
        sys.modules["cv2"] = None
        sys.modules["pupil_apriltags"] = None
        from avp_opt.cli import main
        sys.exit(main(["simulate", "--distance", "1.5", "--mode", "avp", "--seed", "0",
                       "--detection", "analytic"]))
        """
    )
    assert out.returncode == 0, out.stderr
    assert "SUCCESS" in out.stdout
