"""The matchers and the pipeline on a real pair, offline: the bench's scoring and perturbations,
and the real-image path through the whole pipeline into a rerun recording.

The fixture ``tests/data/motorcycle_256x240.npz`` is the bench's first view of Middlebury 2014
Motorcycle (the whole scene at 0.48; ``experiments/real_stereo.py --write-fixture`` rewrites it):
both images as PNG and the per-cell ground truth of both references.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

import stereo_sketch as ss
from stereo_sketch.replay_vision import main as replay_main
from stereo_sketch.replay_vision import parse_box, replay_vision
from stereo_sketch.robot.frames import Frame, FrameError, FrameRecorder
from tests import reference_matchers as ref
from tests.experiment_scripts import load

ROOT = Path(__file__).resolve().parent.parent
FIXTURE = ROOT / "tests" / "data" / "motorcycle_256x240.npz"
Grey = NDArray[np.uint8]


rs = load("real_stereo")


def _fixture() -> tuple[str, Grey, Grey, Any]:
    name, left, right, truths = rs.load_fixture(FIXTURE)
    return str(name), left, right, truths


def _score_both(cfg: ss.StereoConfig, left: Grey, right: Grey, truths: Any) -> Any:
    both = ss.StereoMatcher(cfg).match_both(left, right)
    score = rs.Score()
    score.add(np.asarray(both.left.disparity), *truths.left)
    score.add(np.asarray(both.right.disparity), *truths.right)
    return score


# ----------------------------------------------------------------------- the bench's parts
def test_cell_truth_scores_one_surface_and_not_an_edge_or_unknown() -> None:
    truth = np.full((240, 256), 12.0, np.float32)
    truth[:, 16:32] += np.linspace(0.0, 1.5, 16, dtype=np.float32)  # a slant: still scored
    truth[:, 40:56] = 30.0  # cell columns 2 and 3 hold depth edges (x = 40 and 56)
    truth[40:56, 64:80] = np.nan  # cell (0, 4) unknown
    med, scored = rs.cell_truth(truth)
    assert med.shape == scored.shape == (10, 16)
    assert bool(scored[0, 0]) and float(med[0, 0]) == 12.0
    assert bool(scored[3, 1])
    assert not scored[:, 2:4].any()  # 8 px at 12 and 8 at 30: no single surface
    assert not bool(scored[0, 4]) and bool(scored[1, 4])
    assert int(scored.sum()) == 160 - 20 - 1


def test_score_counts_density_bad_pixels_and_mean_error() -> None:
    truth = np.full((10, 16), 20.0, np.float32)
    scored = np.zeros((10, 16), np.bool_)
    scored[0, :10] = True
    disparity = np.full((10, 16), np.nan, np.float32)
    disparity[0, :8] = [20.0, 20.5, 21.5, 17.0, 20.0, 20.0, 20.0, 20.0]
    disparity[5, 5] = 99.0  # not scored: ignored
    s = rs.Score()
    s.add(disparity, truth, scored)
    assert (s.scored, s.matched, s.bad1, s.bad2) == (10, 8, 2, 1)
    assert s.density == 80.0 and s.bad1_pct == 25.0 and s.bad2_pct == 12.5
    assert s.mean_err == pytest.approx((0.5 + 1.5 + 3.0) / 8)


def test_right_truth_is_the_left_warped_with_the_nearer_surface_winning() -> None:
    left = np.full((4, 40), 5.0, np.float32)
    left[:, 20:24] = 9.0  # a nearer strip: at right x 11..14, over background from x 15..18
    right = rs.warp_truth_to_right(left)
    assert np.all(right[:, 0:11] == 5.0)
    assert np.all(right[:, 11:15] == 9.0)
    assert np.all(np.isnan(right[:, 35:]))  # nothing in the left image lands there
    # Background that the strip hides in the left image: no truth for the right image there.
    assert np.all(np.isnan(right[:, 15:19]))


def test_perturbations() -> None:
    img = np.arange(240 * 256, dtype=np.int64).reshape(240, 256).astype(np.uint8)
    down = rs.shift_down(img, 2)
    assert np.array_equal(down[2:], img[:-2]) and np.array_equal(down[0], img[0])
    assert down.flags.c_contiguous and rs.shift_down(img, 0) is img
    g = rs.gain_offset(np.array([[0, 100, 255]], np.uint8), 0.8, 30.0)
    assert g.tolist() == [[30, 110, 234]]
    assert [name for name, _ in rs.conditions()][:2] == ["as is", "right 1 px lower"]


def test_fixture_round_trip(tmp_path: Path) -> None:
    name, left, right, _ = _fixture()
    pair = rs.Pair(name, left, right, np.full(left.shape, 10.0, np.float32))
    path = tmp_path / "fx.npz"
    rs.save_fixture(pair, path)
    n2, l2, r2, t2 = rs.load_fixture(path)
    assert n2 == name and np.array_equal(l2, left) and np.array_equal(r2, right)
    assert bool(t2.left[1].all()) and float(t2.left[0][0, 0]) == 10.0


def test_scores_per_pair_and_pooled() -> None:
    _, left, right, truths = _fixture()
    pairs = [
        (rs.Pair("a", left, right, np.full(left.shape, 5.0, np.float32), "A"), truths),
        (rs.Pair("b", left, right, np.full(left.shape, 5.0, np.float32), "B"), truths),
        (rs.Pair("c", left, right, np.full(left.shape, 5.0, np.float32), "B"), truths),
    ]
    every = np.full((10, 16), 7.0, np.float32)
    groups = rs.evaluate_groups(lambda lft, rgt: (every, None), pairs, lambda im: im)
    assert list(groups) == ["A", "B", "pooled"]
    a, b, pooled = (groups[k][0] for k in ("A", "B", "pooled"))
    n = int(truths.left[1].sum())
    assert (a.scored, b.scored, pooled.scored) == (n, 2 * n, 3 * n)
    assert pooled.matched == a.matched + b.matched and groups["A"][1] is None
    assert rs.evaluate(lambda lft, rgt: (every, None), pairs, lambda im: im)[0] == pooled


def test_aloe_views_fit_and_a_missing_package_is_a_clear_error(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    data: Any = sys.modules["real_data"]
    src = np.zeros((1110, 1282), np.uint8)
    truth = np.full((1110, 1282), 100.0, np.float32)
    views = [data.make_view(src, src, truth, v) for v in data.ALOE_VIEWS]
    assert len(views) == 9 and all(v.left.shape == (240, 256) for v in views)
    # The whole scene at 240/1110: the truth scales with the image.
    assert float(views[0].truth_left[100, 100]) == pytest.approx(100.0 * 240 / 1110, rel=1e-5)
    monkeypatch.setattr(data, "ALOE_INSTALLED", tmp_path / "none")
    monkeypatch.setenv("PATH", str(tmp_path))  # no apt-get
    with pytest.raises(SystemExit, match="opencv-doc"):
        data.aloe_folder(tmp_path / "cache")


# -------------------------------------------------------------------- the real pair itself
def test_fixture_is_a_real_pair_with_ground_truth() -> None:
    name, left, right, truths = _fixture()
    assert name == "whole x0.48"
    assert left.shape == right.shape == (240, 256) and left.dtype == np.uint8
    assert int(truths.left[1].sum()) == 30 and int(truths.right[1].sum()) == 27
    scored = truths.left[0][truths.left[1]]
    assert 3.0 < float(scored.min()) and float(scored.max()) < 30.0


def test_native_matcher_on_the_real_pair() -> None:
    """The defaults' figures on the fixture (both references pooled; measured 55 of the 57
    scored cells matched, none more than 1 px off, mean error 0.106 px; f830ae6's rules, plain
    SAD among them: 42, 3 and 0.222 px), with some margin."""
    _, left, right, truths = _fixture()
    s = _score_both(ss.StereoConfig(), left, right, truths)
    assert s.scored == 57
    assert s.matched >= 50 and s.bad1 == 0 and s.mean_err <= 0.12
    before = _score_both(rs.with_fields(ss.StereoConfig(), **rs.EARLIER), left, right, truths)
    assert before.matched <= 44 and before.bad1 >= 2


def test_the_edge_reach_on_the_real_pair() -> None:
    """A fine cell whose invalid coarse cell the image cut searches to the image edge (with
    ``reject_cut_edge``): the right-referenced partners of the left cells in grid columns
    14–15 lie where the coarse block cannot reach. Measured on the fixture, the dy rule off: all
    5 scored left cells there matched (3 without the edge rule), 55 of 57 cells in all, none
    bad (the dy rule drops one of the 5, matched 3 rows off: see the dy rule's test)."""
    _, left, right, truths = _fixture()
    counts = []
    no_dy = ss.StereoConfig(max_dy_from_median=0.0)
    for cfg in (no_dy, ss.StereoConfig(reject_cut_edge=False, max_dy_from_median=0.0)):
        d = np.asarray(ss.StereoMatcher(cfg).match_both(left, right).left.disparity)
        scored = truths.left[1][:, 14:]
        counts.append(int((scored & np.isfinite(d[:, 14:])).sum()))
        assert np.all(
            np.abs(d[:, 14:] - truths.left[0][:, 14:])[scored & np.isfinite(d[:, 14:])] <= 1
        )
    assert counts[0] == 5 > counts[1]
    assert _score_both(no_dy, left, right, truths).matched >= 55


def test_the_rematch_on_the_real_pair_equals_reference_and_loses_nothing() -> None:
    """The re-match (``rematch``, default on, off in the pipeline's config) on the fixture, as
    is and with the right image 2 px lower: the numpy reference agrees bit for bit, and it adds
    valid cells (measured 112 -> 119 left, 109 -> 117 right as is) without losing a scored one
    or making one wrong."""
    _, left, right, truths = _fixture()
    assert ss.StereoConfig().rematch and not ss.StereoConfig.pipeline_default().rematch
    for k in (0, 2):
        lower = rs.shift_down(right, k)
        valid = []
        for rematch in (False, True):
            both = ss.StereoMatcher(ss.StereoConfig(rematch=rematch)).match_both(left, lower)
            want_l, want_r = ref.stereo_match_both(
                left, lower, ref.RefStereoConfig(rematch=rematch)
            )
            for got, want in ((both.left, want_l), (both.right, want_r)):
                assert np.array_equal(np.asarray(got.reason), want.level.reason)
                assert np.array_equal(np.asarray(got.dx), want.level.dx)
                assert np.array_equal(np.asarray(got.disparity), want.disparity, equal_nan=True)
            valid.append(
                int(np.asarray(both.left.valid).sum() + np.asarray(both.right.valid).sum())
            )
        on = _score_both(ss.StereoConfig(), left, lower, truths)
        off = _score_both(ss.StereoConfig(rematch=False), left, lower, truths)
        assert on.matched >= off.matched and on.bad1 <= off.bad1
        assert valid[1] > valid[0]


def test_vertical_search_absorbs_a_2_px_calibration_error_on_the_real_pair() -> None:
    _, left, right, truths = _fixture()
    lower = rs.shift_down(right, 2)
    with_search = _score_both(ss.StereoConfig(), left, lower, truths)
    without = _score_both(
        ss.StereoConfig(coarse_search_h=16, fine_search_h=16), left, lower, truths
    )
    # Measured: 55 cells, none bad, with the search; 19 of 44 bad without.
    assert with_search.matched >= 50 and with_search.bad1 == 0
    assert without.bad1 >= 10


def test_the_dy_rule_on_the_real_pair_keeps_a_calibration_offset() -> None:
    """The frame-wide dy rule on the fixture, as is and with the right image 2 px lower: a
    calibration offset moves the median with every cell, so the rule keeps them; the cells it
    rejects are exactly the valid ones of the rule off more than the bound from their median,
    now not unique. Measured: it drops 2 of the fixture's scored cells either way, both right
    in dx and matched 3 and 5 rows off (vertical structure), and no wrong one (there is none).
    The re-match off, which searches such cells again within the bound (its dy-bounded pass)."""
    _, left, right, truths = _fixture()
    assert ss.StereoConfig().max_dy_from_median == 2.0
    assert ss.StereoConfig.pipeline_default().max_dy_from_median == 0.0
    on_cfg = ss.StereoConfig(rematch=False)
    off_cfg = ss.StereoConfig(max_dy_from_median=0.0, rematch=False)
    for k in (0, 2):
        lower = rs.shift_down(right, k)
        on = _score_both(on_cfg, left, lower, truths)
        off = _score_both(off_cfg, left, lower, truths)
        assert on.bad1 == 0 and on.matched >= off.matched - 2 and on.matched >= 50
        a = ss.StereoMatcher(on_cfg).match_both(left, lower)
        b = ss.StereoMatcher(off_cfg).match_both(left, lower)
        for ra, rb, median in ((a.left, b.left, k), (a.right, b.right, -k)):
            valid, dy = np.asarray(rb.valid), np.asarray(rb.dy)
            assert abs(float(np.median(dy[valid])) - median) <= 1.0
            stray = valid & (np.abs(dy - np.median(dy[valid])) > 2.0)
            reason = np.asarray(ra.reason)
            assert bool(np.all(reason[stray] == ss.REASON_NOT_UNIQUE))
            assert np.array_equal(reason[~stray], np.asarray(rb.reason)[~stray])
    cfg = ss.StereoConfig()
    cfg.max_dy_from_median = 1.5
    assert cfg.max_dy_from_median == 1.5
    for bad in (-0.5, float("nan"), float("inf"), "2"):
        with pytest.raises(ss.VisionError, match="max_dy_from_median"):
            cfg.max_dy_from_median = bad  # type: ignore[assignment]
    assert cfg.max_dy_from_median == 1.5


def test_prefilter_on_the_real_pair_and_through_a_gain_and_offset() -> None:
    """The x-Sobel prefilter alone, the other rules f830ae6's, on the fixture (measured: 45 of
    57 cells, none more than 1 px off, mean 0.118 px), and with the right camera at 0.8·I + 30,
    where plain SAD keeps 22 cells and the prefilter all 45 (mean 0.123 px)."""
    _, left, right, truths = _fixture()
    plain_cfg = rs.with_fields(ss.StereoConfig(), **rs.EARLIER)
    sobel = rs.with_fields(plain_cfg, prefilter="xsobel")
    assert ss.StereoConfig().prefilter == "xsobel" and sobel.prefilter_cap == 31
    s = _score_both(sobel, left, right, truths)
    assert s.matched >= 43 and s.bad1 == 0 and s.mean_err <= 0.15
    dim = rs.gain_offset(right)
    g = _score_both(sobel, left, dim, truths)
    plain = _score_both(plain_cfg, left, dim, truths)
    assert g.matched >= 43 and g.bad1 == 0 and g.mean_err <= 0.15
    assert plain.matched < 30
    with pytest.raises(ss.VisionError, match="prefilter"):
        ss.StereoConfig(prefilter="sobel")
    with pytest.raises(ss.VisionError, match="prefilter_cap"):
        ss.StereoConfig(prefilter_cap=128)


def test_subpixel_fit_option() -> None:
    assert ss.StereoConfig().subpixel_fit == "equiangular"
    _, left, right, _ = _fixture()
    for fit in ("equiangular", "parabola"):
        m = ss.StereoMatcher(ss.StereoConfig(subpixel_fit=fit)).match(left, right)
        frac = np.asarray(m.dx_subpixel) - np.asarray(m.dx)
        assert np.all(np.abs(frac) <= 0.5) and np.any(frac != 0.0)
    a = ss.StereoMatcher(ss.StereoConfig(subpixel_fit="equiangular")).match(left, right)
    b = ss.StereoMatcher(ss.StereoConfig(subpixel_fit="parabola")).match(left, right)
    assert np.array_equal(np.asarray(a.dx), np.asarray(b.dx))
    assert not np.array_equal(np.asarray(a.dx_subpixel), np.asarray(b.dx_subpixel))
    with pytest.raises(ss.VisionError, match="subpixel_fit"):
        ss.StereoConfig(subpixel_fit="cubic")


def test_dx_uniqueness_and_the_overlap_lr_rule_on_the_real_pair() -> None:
    """Each rule alone, with the prefilter, on the fixture (measured: 45 of 57 cells with the
    3×3 span and the centre's cell, 46 with the dx span, 49 with the overlap rule as well;
    none more than 1 px off). The 3×3 span calls a block that matches itself two rows away
    not unique; the centre's cell may be one whose own match left the image."""
    _, left, right, truths = _fixture()

    def score(span: str, rule: str) -> Any:
        cfg = ss.StereoConfig(
            prefilter="xsobel",
            reject_cut_edge=False,
            low_texture_uniqueness=0.0,
            uniqueness_span=span,
            lr_rule=rule,
            max_dy_from_median=0.0,
        )
        return _score_both(cfg, left, right, truths)

    dxdy, dx, both = score("dxdy", "centre"), score("dx", "centre"), score("dx", "overlap")
    assert dxdy.matched < dx.matched < both.matched
    assert both.matched >= 48 and dxdy.bad1 == dx.bad1 == both.bad1 == 0
    assert both.mean_err <= 0.12


def test_weak_texture_with_a_distinct_match_on_the_real_pair() -> None:
    """``low_texture_uniqueness`` on the fixture (measured: 52 of 57 cells with 0.6, 49 with
    0, none more than 1 px off either way): the cells it adds are under ``min_texture`` and
    their match is unique by far."""
    _, left, right, truths = _fixture()
    off = ss.StereoConfig(low_texture_uniqueness=0.0)
    on, without = (
        _score_both(ss.StereoConfig(), left, right, truths),
        _score_both(off, left, right, truths),
    )
    assert ss.StereoConfig().low_texture_uniqueness == 0.6
    assert on.matched >= without.matched + 2 and on.bad1 == without.bad1 == 0
    a = ss.StereoMatcher(ss.StereoConfig()).match_both(left, right).left
    b = ss.StereoMatcher(off).match_both(left, right).left
    gained = np.asarray(a.valid) & ~np.asarray(b.valid)
    assert bool(gained.any())
    assert bool(np.all(np.asarray(b.reason)[gained] == ss.REASON_LOW_TEXTURE))
    assert bool(np.all(np.asarray(a.texture)[gained] < 3.0))
    ratio = np.asarray(a.min_sad)[gained] / np.asarray(a.second_sad)[gained]
    assert bool(np.all(ratio < 0.6))


@pytest.mark.parametrize("sigma", [0.5, 1.0, 2.0])
def test_sensor_noise_is_not_forgiven_as_a_distinct_match(sigma: float) -> None:
    """A flat and a gently shaded scene under independent sensor noise in each camera (measured
    over 5 seeds: min/second ≥ 0.81 for every cell, texture 0.5–2.3): every cell stays
    low-texture with the defaults; a rule as loose as 0.9 would pass some."""
    rng = np.random.default_rng(int(sigma * 10))
    shade = 120.0 + np.linspace(0.0, 40.0, 296)[None, :] + np.linspace(0.0, 20.0, 248)[:, None]

    def camera(x0: int) -> Grey:
        noisy = shade[4:244, x0 : x0 + 256] + rng.normal(0.0, sigma, (240, 256))
        out: Grey = np.clip(np.rint(noisy), 0, 255).astype(np.uint8)
        return out

    left, right = camera(20), camera(14)
    both = ss.StereoMatcher(ss.StereoConfig()).match_both(left, right)
    for res in (both.left, both.right):
        assert bool(np.all(np.asarray(res.texture) < 3.0))
        assert bool(np.all(np.asarray(res.reason) == ss.REASON_LOW_TEXTURE))
    loose = ss.StereoMatcher(ss.StereoConfig(low_texture_uniqueness=0.9)).match_both(left, right)
    assert bool(np.any(np.asarray(loose.left.reason) != ss.REASON_LOW_TEXTURE))


def test_rule_options_are_checked() -> None:
    cfg = ss.StereoConfig()
    for name, bad in (
        ("uniqueness_span", "dy"),
        ("lr_rule", "any"),
        ("reject_cut_edge", 1.5),
        ("low_texture_uniqueness", 1.5),
        ("low_texture_uniqueness", -0.1),
        ("low_texture_uniqueness", float("nan")),
        ("low_texture_uniqueness", "0.6"),
    ):
        with pytest.raises(ss.VisionError, match=name):
            setattr(cfg, name, bad)
    assert cfg == ss.StereoConfig()  # a refused assignment leaves it unchanged
    cfg.lr_rule = "centre"
    cfg.uniqueness_span = "dxdy"
    cfg.reject_cut_edge = False
    assert (cfg.lr_rule, cfg.uniqueness_span, cfg.reject_cut_edge) == ("centre", "dxdy", False)


# ----------------------------------------------------- the real-image path through the pipeline
def _record_pan(folder: Path, shifts: list[int]) -> None:
    """Frames of the real pair panned sideways by ``shifts`` px, in the replay format."""
    _, left, right, _ = _fixture()
    rec = FrameRecorder(folder)
    for i, k in enumerate(shifts):
        pair = [
            np.ascontiguousarray(np.pad(im, ((0, 0), (0, k)), mode="edge")[:, k:])
            for im in (left, right)
        ]
        rec.write(Frame(pair[0], pair[1], 0.1 * i, i))
    rec.close()


def test_real_frames_through_the_whole_pipeline_into_rerun(tmp_path: Path) -> None:
    folder = tmp_path / "pan"
    _record_pan(folder, [0, 8, 16, 24])
    rrd = tmp_path / "real.rrd"
    steps = replay_vision(folder, rrd)
    assert [s.index for s in steps] == [0, 1, 2, 3]
    assert rrd.stat().st_size > 10_000
    _, _, _, truths = _fixture()
    med, scored = truths.left
    first = np.asarray(steps[0].output.left.disparity)
    ok = scored & np.isfinite(first)
    assert int(ok.sum()) >= 20  # of 30 scored cells (measured 23, one more than 1 px off)
    assert float(np.abs(first[ok] - med[ok]).mean()) <= 0.3
    # The nearest region is the target and is tracked through the pan, with a state.
    for s in steps:
        assert s.output.left.target_box is not None
        assert s.output.state_id is not None
    # The scene moved left by 24 px over the pan: so did the target's box in both images
    # (the nearest region, the motorcycle, fills most of the view; boxes move by whole cells).
    for cam in ("left", "right"):
        first_box = getattr(steps[0].output, cam).target_box
        last_box = getattr(steps[-1].output, cam).target_box
        assert last_box[2] < first_box[2], cam


def test_replay_vision_limit_box_and_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    folder = tmp_path / "pan"
    _record_pan(folder, [0, 2, 4])
    steps = replay_vision(folder, None, box=(96.0, 60.0, 160.0, 200.0), limit=2)
    assert len(steps) == 2
    assert replay_main([str(folder), str(tmp_path / "o.rrd"), "--limit", "1"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert parse_box("1,2,3,4") == (1.0, 2.0, 3.0, 4.0)
    with pytest.raises(ValueError, match="box"):
        parse_box("1,2,3")
    with pytest.raises(ValueError, match="box"):
        parse_box("5,2,3,4")
    with pytest.raises(ValueError, match="limit"):
        replay_vision(folder, None, limit=0)
    with pytest.raises(FrameError, match="no such recording folder"):
        replay_vision(tmp_path / "missing", None)
    assert replay_main([str(tmp_path / "missing"), str(tmp_path / "x.rrd")]) == 2
    assert "error:" in capsys.readouterr().err
