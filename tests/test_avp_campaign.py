"""The AVP-against-one-shot campaign in quick form (the full run: ``python -m
benchmarks.avp_campaign``, 10 seeds at 1.5, 3.5 and 7.5 m)."""

from __future__ import annotations

import pytest

from benchmarks import avp_campaign


@pytest.fixture(scope="module")
def rows() -> dict[tuple[float, str], avp_campaign.CampaignRow]:
    out = avp_campaign.run(distances=(1.5, 3.5, 7.5), seeds=(0, 1))
    return {(r.distance, r.mode): r for r in out}


def test_avp_perches_at_every_distance(rows) -> None:
    for d in (1.5, 3.5, 7.5):
        assert rows[(d, "avp")].success_rate == 1.0, rows[(d, "avp")]


def test_avp_intercepts_closer_than_oneshot_at_7p5_m(rows) -> None:
    """The paper's table "sim center error": at 7.5 m the one-shot plan inherits the
    far-range localisation error; AVP re-localises on the way in."""
    assert rows[(7.5, "avp")].interception_mean_m < rows[(7.5, "oneshot")].interception_mean_m


def test_anticipation_error_is_centimetres(rows) -> None:
    for d in (1.5, 3.5, 7.5):
        an = rows[(d, "avp")].anticipation_rmse
        assert 0.0 < max(an.values()) < 0.03, an


def test_quick_command_prints_the_table(
    rows, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    calls = []

    def fake_run(distances, seeds, detection, **kw):  # noqa: ANN001, ANN202
        calls.append((tuple(distances), tuple(seeds), detection))
        return list(rows.values())  # the fixture ran exactly what --quick asks for

    monkeypatch.setattr(avp_campaign, "run", fake_run)
    assert avp_campaign.main(["--quick"]) == 0
    assert calls == [((1.5, 3.5, 7.5), (0, 1), "analytic")]
    out = capsys.readouterr().out
    assert out.splitlines()[0].split()[:3] == ["dist", "mode", "n"]
    assert len(out.splitlines()) == 7  # header + 3 distances x 2 modes
