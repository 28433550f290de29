"""End to end: `pipeline run` on synthetic experiments with a known answer, as users run it."""

import dataclasses
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipeline import synth
from pipeline.cli import EXIT_OK, EXIT_SEQUENCE_FAILED, main
from pipeline.config import Settings
from pipeline.io import load_sequence
from pipeline.run import analyse_sequence


def truth_of(exp):
    return json.loads((synth.truth_dir(exp) / "truth.json").read_text())


def reports(out):
    return pd.concat(
        [pd.read_csv(p).assign(condition=p.stem) for p in sorted((out / "reports").glob("*.csv"))], ignore_index=True
    )


def joined(exp, out):
    """Report rows beside their true values."""
    truth = truth_of(exp)
    rows = []
    for _, r in reports(out).iterrows():
        t = truth["conditions"][r["condition"]]["sequences"][r["sequence"]]
        rows.append(
            {
                **r.to_dict(),
                **{f"true_{k}": t[k] for k in ("xi_pa_s_per_m", "v1_fit_um_per_s", "cell_length_um", "epsilon")},
            }
        )
    return pd.DataFrame(rows)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """Two rigidities, one static cell each, small frames: the default settings."""
    exp = synth.write_experiment(tmp_path_factory.mktemp("tiny") / "exp", seed=3, preset="tiny")
    code = main(["run", str(exp), "-q"])
    return exp, exp / "results", code


@pytest.fixture(scope="module")
def oblique(tmp_path_factory):
    """A cell at 40 degrees off the image axes, off-centre, wide track (large eps), 8 kPa."""
    exp = synth.write_experiment(
        tmp_path_factory.mktemp("oblique") / "exp",
        seed=5,
        preset="tiny",
        angle_deg=40.0,
        shape_yx=(176, 176),
        track_width_um=13.0,
        conditions={"8kPa": 8.0},
    )
    out = exp.parent / "out"
    code = main(["run", str(exp), "--out", str(out), "-q"])
    return exp, out, code


def test_run_writes_every_output(tiny):
    exp, out, code = tiny
    assert code == EXIT_OK
    assert sorted(p.name for p in (out / "reports").iterdir()) == ["28kPa.csv", "5kPa.csv"]
    summary = pd.read_csv(out / "summary.csv")
    assert list(summary["n_ok"]) == [1, 1]
    run = json.loads((out / "run.json").read_text())
    assert run["versions"]["pipeline"] and {"register", "piv", "fit"} <= set(run["sequences"][0]["timings"])
    seq = out / "sequences" / "5kPa" / "seq01"
    for name in ("profile.csv", "beads.csv", "flow.csv", "drift.csv", "profile.png", "overlay.png", "beads.png"):
        assert (seq / name).stat().st_size > 0, name
    profile = pd.read_csv(seq / "profile.csv")
    assert set(profile["quantity"]) == {"flow_um_per_s", "displacement_um"}
    assert (profile.groupby("quantity").size() == 40).all()  # the paper's 40 bins


@pytest.mark.parametrize("scene", ["tiny", "oblique"])
def test_run_recovers_xi_v1_and_length(scene, request):
    exp, out, code = request.getfixturevalue(scene)
    assert code == EXIT_OK
    table = joined(exp, out)
    for _, r in table.iterrows():
        # Tolerances of the synthetic-data issue at the default noise.
        assert r["xi_pa_s_per_m"] == pytest.approx(r["true_xi_pa_s_per_m"], rel=0.10)
        assert r["v1_um_per_s"] == pytest.approx(r["true_v1_fit_um_per_s"], rel=0.05)
        assert r["cell_length_um"] == pytest.approx(r["true_cell_length_um"], rel=0.03)
        assert r["model"] == "static"  # the synthetic cells do not move


def test_paper_m0_form_underestimates_xi_by_the_predicted_factor(tiny):
    """The printed form x*M0 drops M1: it over-predicts |u|, so its xi is low.

    The ratio xi_M0 / xi is a property of eps and of where the beads are; for
    eps ~ 0.4 it is ~0.6 (docs/contact_model.md). On the data it must be
    clearly below 1 and equal the ratio of the two least-squares slopes.
    """
    exp, out, _ = tiny
    table = joined(exp, out)
    ratio = table["xi_m0_pa_s_per_m"] / table["xi_pa_s_per_m"]
    assert ((ratio > 0.4) & (ratio < 0.8)).all(), ratio.tolist()
    # and the M0 estimate misses the truth by more than the exact one does
    err_m0 = abs(table["xi_m0_pa_s_per_m"] / table["true_xi_pa_s_per_m"] - 1)
    err = abs(table["xi_pa_s_per_m"] / table["true_xi_pa_s_per_m"] - 1)
    assert (err_m0 > 2 * err).all()


def test_a_bad_sequence_does_not_stop_the_good_ones(tiny, tmp_path):
    exp, _, _ = tiny
    copy = tmp_path / "exp"
    shutil.copytree(exp, copy, ignore=shutil.ignore_patterns("results"))
    bad = copy / "5kPa" / "seq02"
    shutil.copytree(copy / "5kPa" / "seq01", bad)
    data = (bad / "actin.tif").read_bytes()
    (bad / "actin.tif").write_bytes(data[: len(data) // 2])
    code = main(["run", str(copy), "-q"])
    assert code == EXIT_SEQUENCE_FAILED
    table = reports(copy / "results").set_index(["condition", "sequence"])
    assert table.loc[("5kPa", "seq01"), "status"] == "ok"
    assert table.loc[("28kPa", "seq01"), "status"] == "ok"
    status = table.loc[("5kPa", "seq02"), "status"]
    assert status.startswith("failed:") and "actin.tif" in status and "truncated" in status


def test_no_cell_is_a_clear_failure(tiny, tmp_path):
    exp, _, _ = tiny
    copy = tmp_path / "exp"
    shutil.copytree(exp, copy, ignore=shutil.ignore_patterns("results"))
    import tifffile

    seq = copy / "28kPa" / "seq01"
    actin = tifffile.imread(seq / "actin.tif")
    flat = np.random.default_rng(0).poisson(100, actin.shape).astype(np.uint16)
    tifffile.imwrite(seq / "actin.tif", flat, photometric="minisblack")
    assert main(["run", str(copy), "-q"]) == EXIT_SEQUENCE_FAILED
    table = reports(copy / "results").set_index(["condition", "sequence"])
    status = table.loc[("28kPa", "seq01"), "status"]
    assert status.startswith("failed:") and "cell" in status and "internal error" not in status
    assert table.loc[("5kPa", "seq01"), "status"] == "ok"


def test_parallel_jobs_give_the_same_reports(tiny, tmp_path):
    exp, out, _ = tiny
    assert main(["run", str(exp), "--out", str(tmp_path / "par"), "--jobs", "2", "-q"]) == EXIT_OK
    cols = ["sequence", "xi_pa_s_per_m", "v1_um_per_s", "cell_length_um", "n_points"]
    pd.testing.assert_frame_equal(reports(out)[cols], reports(tmp_path / "par")[cols])


@pytest.mark.parametrize(
    "overrides, what",
    [
        (dict(rest_drift_px=25.0, drift_step_px=2.0), "large drift"),
        (dict(bead_density_per_um2=0.03), "sparse beads"),
    ],
)
def test_hard_scenes_give_a_sensible_answer_or_a_clear_refusal(tmp_path, overrides, what):
    exp = synth.write_experiment(tmp_path / "exp", seed=11, preset="tiny", conditions={"8kPa": 8.0}, **overrides)
    main(["run", str(exp), "-q"])
    (row,) = joined(exp, exp / "results").to_dict("records")
    if row["status"] == "ok":
        # sensible: within a factor that the bootstrap interval admits
        assert row["xi_low_pa_s_per_m"] <= row["true_xi_pa_s_per_m"] * 1.1
        assert row["xi_high_pa_s_per_m"] >= row["true_xi_pa_s_per_m"] * 0.9
        assert row["xi_pa_s_per_m"] == pytest.approx(row["true_xi_pa_s_per_m"], rel=0.5), what
    else:
        assert "internal error" not in row["status"], row["status"]


def test_a_crawling_cell_is_fitted_by_the_motile_model(tmp_path):
    """A cell translating at V: the run detects it and the traveling-wave model recovers xi."""
    exp = synth.write_experiment(
        tmp_path / "exp",
        seed=2,
        preset="motile",
        pixel_size_um=0.2,
        shape_yx=(208, 400),
        n_frames=8,
        conditions={"5kPa": 5.0},
        n_sequences=1,
        cell_length_um=42.0,
        angle_deg=5.0,
        cell_speed_um_per_s=0.15,
    )
    assert main(["run", str(exp), "-q"]) == EXIT_OK
    (row,) = joined(exp, exp / "results").to_dict("records")
    truth = truth_of(exp)["conditions"]["5kPa"]["sequences"]["seq01"]
    assert row["model"] == "motile" and row["translating"]
    # the axis sign is the pipeline's own choice: compare speeds
    assert abs(row["cell_speed_um_per_s"]) == pytest.approx(truth["cell_speed_um_per_s"], rel=0.15)
    # the tolerance for a motile cell
    assert row["xi_pa_s_per_m"] == pytest.approx(row["true_xi_pa_s_per_m"], rel=0.15)
    # the exact static closed form, blind to the substrate velocity, is visibly off (-32% here)
    assert abs(row["xi_static_pa_s_per_m"] / row["true_xi_pa_s_per_m"] - 1) > 0.2


def test_max_frames_limits_every_stage_to_the_first_frames(tiny, tmp_path):
    exp, _, _ = tiny
    out = tmp_path / "out"
    assert main(["run", str(exp), "--out", str(out), "-q", "--set", "sequence.max_frames=3"]) == EXIT_OK
    table = reports(out)
    assert (table["n_frames"] == 3).all()
    assert pd.read_csv(out / "sequences" / "5kPa" / "seq01" / "flow.csv")["frame"].max() == 1


def test_no_figures_writes_the_same_tables_without_figures_and_figures_come_back_on_request(tiny, tmp_path):
    exp, out_full, _ = tiny
    out = tmp_path / "out"
    assert main(["run", str(exp), "--out", str(out), "-q", "--no-figures"]) == EXIT_OK
    seq = out / "sequences" / "5kPa" / "seq01"
    assert not list(seq.rglob("*.png"))
    # the analysis itself does not depend on it
    pd.testing.assert_frame_equal(reports(out), reports(out_full))
    assert json.loads((out / "run.json").read_text())["settings"]["sequence"]["figures"] is False
    # the same command without the option draws them: the sequence is analysed again, not kept
    assert main(["run", str(exp), "--out", str(out), "-q"]) == EXIT_OK
    assert (seq / "profile.png").stat().st_size > 0 and (seq / "thumbs" / "profile.png").exists()


def test_only_beads_inside_the_track_strip_enter_the_fit():
    from types import SimpleNamespace

    from pipeline.run import beads_under_cell

    mask = np.zeros((60, 100), bool)
    mask[10:50, 10:90] = True  # a cell 40 px wide on a track 20 px wide (lamellipodium)
    cell = SimpleNamespace(mask=mask, centre_xy=np.array([49.5, 29.5]), axis_xy=np.array([1.0, 0.0]), length_px=80.0)
    ys = np.array([12.0, 22.0, 29.5, 37.0, 47.0])
    beads = pd.DataFrame({"bead": np.arange(5), "frame": 0, "x_px": 40.0, "y_px": ys, "dx_um": 0.1, "dy_um": 0.0})
    every = beads_under_cell(beads, [cell], 0.5)
    strip = beads_under_cell(beads, [cell], 0.5, track_width_um=10.0)
    assert len(every) == 5  # all under the mask
    # lateral offsets -8.75, -3.75, 0, 3.75, 8.75 um: only |y| <= 5 um stay
    assert sorted(strip["bead"]) == [1, 2, 3]
    assert np.abs(strip["y_um"]).max() <= 5.0


def test_implausible_values_reach_the_report_row_and_run_json_as_warnings(tmp_path):
    from conftest import TOML, make_experiment

    from pipeline.config import Settings
    from pipeline.io import load_experiment
    from pipeline.run import run_experiment

    root = make_experiment(tmp_path / "exp", toml=TOML.replace("young_modulus_kpa = 5.0", "young_modulus_kpa = 5000"))
    (row,) = run_experiment(load_experiment(root), Settings(), tmp_path / "out")  # noise images: fails, but flagged
    assert "young_modulus_kpa = 5000 is outside the plausible range" in row["warnings"]
    (record,) = json.loads((tmp_path / "out" / "run.json").read_text())["sequences"]
    assert record["warnings"] == row["warnings"]


def test_an_empty_condition_stays_in_the_summary():
    from pipeline.run import summarise

    rows = [{"condition": "soft", "sequence": "a", "status": "ok", "young_modulus_kpa": 5.0, "xi_pa_s_per_m": 1e9}]
    table = summarise(rows, empty_conditions=("stiff",))
    assert table["condition"].tolist() == ["soft", "stiff"] and table["n"].tolist() == [1, 0]


@pytest.fixture(scope="module")
def sample_sequence():
    from pipeline.io import load_experiment

    exp = load_experiment(Path(__file__).parents[1] / "sample_data" / "demo")
    info = next(s for s in exp.sequences if s.condition == "5kPa")
    return info, load_sequence(info)


@pytest.fixture(scope="module")
def sample_reference(sample_sequence):
    info, data = sample_sequence
    return analyse_sequence(data, info.acquisition, Settings()).row


@pytest.mark.parametrize("scale", ["x1e-3", "x1e3", "unit"])
def test_a_linear_rescaling_of_the_images_gives_the_same_result(sample_sequence, sample_reference, scale):
    # every intensity threshold is relative to the image's own noise and range:
    # counts scaled by 1e-3 or 1e3, or to [0, 1] as a 32-bit conversion of a
    # 16-bit image leaves them, must give the same analysis
    info, data = sample_sequence
    f = {
        "x1e-3": lambda a: a * np.float32(1e-3),
        "x1e3": lambda a: a * np.float32(1e3),
        "unit": lambda a: a / np.float32(65535),
    }[scale]
    scaled = dataclasses.replace(
        data,
        actin=f(data.actin),
        beads=f(data.beads),
        rest=f(data.rest),
        blank=None if data.blank is None else f(data.blank),
    )
    row = analyse_sequence(scaled, info.acquisition, Settings()).row
    assert row["n_beads"] == sample_reference["n_beads"]
    assert row["cell_length_um"] == pytest.approx(sample_reference["cell_length_um"], rel=1e-6)
    # float32 rounding of the scaled pixels (relative 6e-8) moves the iterative
    # bead and flow fits by up to ~1e-5 relative; a threshold effect is >= 1e-3
    assert row["xi_pa_s_per_m"] == pytest.approx(sample_reference["xi_pa_s_per_m"], rel=1e-4)
    assert row["v1_um_per_s"] == pytest.approx(sample_reference["v1_um_per_s"], rel=1e-4)


def _bar_cell(frame_shape=(60, 100)):
    """A horizontal cell 80 px long (x 10..89) centred at (49.5, 29.5)."""
    from types import SimpleNamespace

    mask = np.zeros(frame_shape, bool)
    mask[20:40, 10:90] = True
    return SimpleNamespace(
        mask=mask, distractors=None, centre_xy=np.array([49.5, 29.5]), axis_xy=np.array([1.0, 0.0]), length_px=80.0
    )


def test_the_actin_frames_are_registered_by_their_own_drift_the_blank_and_rest_image_by_the_rest_drift():
    from types import SimpleNamespace

    from pipeline.io import SequenceData
    from pipeline.run.sequence import _registered_images

    actin = np.zeros((2, 9, 11))
    actin[0, 4, 5] = actin[1, 4, 7] = 1.0  # content moved 2 px right in frame 1
    blank = np.zeros((9, 11))
    blank[4, 6] = 1.0
    data = SequenceData(actin=actin, beads=np.zeros_like(actin), rest=blank.copy(), blank=blank)
    drift = SimpleNamespace(frames_xy=np.array([[0.0, 0.0], [2.0, 0.0]]), rest_xy=np.array([1.0, 0.0]))
    registered, registered_blank, registered_rest = _registered_images(data, drift)
    # integer shifts: the spline shift is exact
    assert [np.unravel_index(np.argmax(f), f.shape) for f in registered] == [(4, 5), (4, 5)]
    assert np.unravel_index(np.argmax(registered_blank), blank.shape) == (4, 5)
    assert np.unravel_index(np.argmax(registered_rest), blank.shape) == (4, 5)
    assert _registered_images(dataclasses.replace(data, blank=None), drift)[1] is None


def test_flow_and_beads_are_projected_on_the_cell_axis_and_binned():
    from types import SimpleNamespace

    from pipeline.run.sequence import _projected

    cell = _bar_cell()
    xs = np.arange(12.0, 88.0, 4.0)
    x_norm = (xs - 49.5) / 40.0
    v1 = -0.05  # um/s: the flow v = v1 x of the paper, along +x in the image
    flow = pd.DataFrame({"frame": 0, "x_px": xs, "y_px": 29.5, "vx_um_per_s": v1 * x_norm, "vy_um_per_s": 0.0})
    beads = pd.DataFrame(
        {
            "bead": np.arange(3),
            "frame": 0,
            "x_px": [20.0, 50.0, 80.0],
            "y_px": [29.0, 30.0, 31.0],
            "dx_um": [0.1, 0.0, -0.1],
            "dy_um": 0.0,
        }
    )
    acq = SimpleNamespace(pixel_size_um=0.5, track_width_um=10.0)
    flow_proj, points, slope, profile, _ = _projected(flow, beads, [cell], [cell], acq, Settings())
    assert np.allclose(flow_proj["x"], x_norm) and np.allclose(flow_proj["v_um_per_s"], v1 * x_norm)
    assert slope.v1 == pytest.approx(v1, rel=1e-12)  # exact linear data through the origin
    assert sorted(points["bead"]) == [0, 1, 2] and np.allclose(points.sort_values("bead")["u_um"], [0.1, 0.0, -0.1])
    assert set(profile["quantity"]) == {"flow_um_per_s", "displacement_um"}
    assert profile.groupby("quantity")["n"].sum().to_dict() == {"flow_um_per_s": len(xs), "displacement_um": 3}


def test_replaced_flow_vectors_stay_out_of_the_fit_unless_asked():
    from types import SimpleNamespace

    from pipeline.run.sequence import _projected

    cell = _bar_cell()
    xs = np.arange(12.0, 88.0, 4.0)
    x_norm = (xs - 49.5) / 40.0
    v1 = -0.05
    # the two end vectors failed validation and were replaced by a local mean nearer the centre's flow
    valid = np.abs(x_norm) < 0.9
    vx = np.where(valid, v1 * x_norm, 0.5 * v1 * x_norm)
    flow = pd.DataFrame({"frame": 0, "x_px": xs, "y_px": 29.5, "vx_um_per_s": vx, "vy_um_per_s": 0.0, "valid": valid})
    beads = pd.DataFrame({"bead": [0], "frame": 0, "x_px": [50.0], "y_px": [30.0], "dx_um": [0.0], "dy_um": 0.0})
    acq = SimpleNamespace(pixel_size_um=0.5, track_width_um=10.0)
    flow_proj, _, slope, profile, _ = _projected(flow, beads, [cell], [cell], acq, Settings())
    assert len(flow_proj) == valid.sum() and slope.v1 == pytest.approx(v1, rel=1e-12)
    assert profile[profile["quantity"] == "flow_um_per_s"]["n"].sum() == valid.sum()
    every = Settings(fit=dataclasses.replace(Settings().fit, flow_valid_only=False))
    _, _, slope_all, _, _ = _projected(flow, beads, [cell], [cell], acq, every)
    assert slope_all.v1 > v1 * 0.99  # the replaced ends pull the slope towards zero


#: Unit endings of the report columns (then _median/_q1/_q3 in the summary): um, um/s, kPa, Pa s/m, px, s.
UNIT_SUFFIX = re.compile(r"_(um|um_per_s|kpa|pa_s_per_m|pa_s_m|px|s)(_(median|q1|q3))?$")
#: Numbers without a unit: the paper's eps = 2 delta / L, R^2, the layer's thickness effect and the
#: crawling model's non-dimensional alpha and gamma.
DIMENSIONLESS = {"epsilon", "r2", "thickness_effect", "alpha", "alpha_low", "alpha_high", "gamma"}


def test_every_number_in_the_reports_names_its_unit():
    golden = json.loads((Path(__file__).parent / "golden" / "demo.json").read_text())
    rows = [r for rows in golden["reports"].values() for r in rows] + golden["summary"]
    numbers = {k for r in rows for k, v in r.items() if isinstance(v, float)}  # counts are ints
    assert "xi_pa_s_per_m" in numbers and "epsilon" in numbers  # the golden reports hold the numbers
    assert sorted(c for c in numbers if not UNIT_SUFFIX.search(c) and c not in DIMENSIONLESS) == []


@pytest.mark.slow
def test_a_cell_of_the_crawling_model_is_fitted_by_the_crawling_model(tmp_path):
    """Issue 12 end to end: a traveling wave of the paper's model (5 kPa, tip layers ~ the PIV window)."""
    exp = synth.write_experiment(
        tmp_path / "exp",
        seed=0,
        preset="crawling",
        shape_yx=(256, 512),
        n_frames=8,
        angle_deg=8.0,
        conditions={"5kPa": 5.0},
        n_sequences=1,
    )
    assert main(["run", str(exp), "-q"]) == EXIT_OK
    (row,) = joined(exp, exp / "results").to_dict("records")
    truth = truth_of(exp)["conditions"]["5kPa"]["sequences"]["seq01"]["crawling"]
    assert row["model"] == "motile" and row["motile_model"] == "crawling"
    assert row["xi_identifiability"] == "determined"
    assert row["xi_pa_s_per_m"] == pytest.approx(row["true_xi_pa_s_per_m"], rel=0.10)  # the tolerance
    assert abs(row["predicted_speed_um_per_s"]) == pytest.approx(abs(row["cell_speed_um_per_s"]), rel=0.05)
    assert abs(row["cell_speed_um_per_s"]) == pytest.approx(abs(truth["speed_um_per_s"]), rel=0.05)
    assert row["alpha"] == pytest.approx(truth["alpha"], rel=0.3)


def test_the_fixed_pattern_model_follows_the_registration_and_only_when_the_pattern_is_significant():
    from types import SimpleNamespace

    from pipeline.config import PIVSettings
    from pipeline.io import SequenceData
    from pipeline.run.sequence import _fixed_pattern_frames

    rng = np.random.default_rng(1)
    shape, frames = (120, 160), 6
    cell = np.zeros(shape, bool)
    cell[50:70, 30:130] = True
    shifts = np.array([[0.0, 0.0], [0.4, -0.2], [1.0, 0.3], [1.5, 0.1], [1.2, -0.6], [2.0, 0.0]])
    drift = SimpleNamespace(frames_xy=shifts)
    for sd in (3.0, 0.0):
        pattern = rng.normal(0.0, sd, shape) if sd else 0.0
        actin = rng.poisson(150.0, (frames, *shape)) + 100.0 + pattern
        blank = rng.poisson(150.0, shape) + 100.0 + pattern
        data = SequenceData(actin, actin, blank, blank)
        model = _fixed_pattern_frames(data, cell, drift, PIVSettings())  # objects: the cell in any frame
        if not sd:
            assert model is None  # nothing to correct: the PIV is unchanged
            continue
        assert model.shape == actin.shape
        # the model's variance is the pattern's (10 % : the estimate's
        # scatter at this size), its frames the registered copies of one
        # image: frame 5 (an integer drift, 2 px) shifted back is frame 0
        # (float32 rounding; the border took the edge values)
        assert np.var(model[0]) == pytest.approx(9.0, rel=0.1)
        from pipeline.stages.registration import shift_image

        back = shift_image(model[5], -shifts[5])
        np.testing.assert_allclose(back[10:-10, 10:-10], model[0][10:-10, 10:-10], atol=1e-5)
        assert _fixed_pattern_frames(data, cell, drift, PIVSettings(fixed_pattern=False)) is None


def _resampled(exp: Path, dst: Path, n: int) -> Path:
    """The experiment on an n times finer grid (pixel size / n, the same truth): each image interpolated
    by cubic splines, as a finer camera behind the same optics would see it (pixel replication would add
    the coarse pixels' edges, a static pattern the PIV correlates at zero displacement)."""
    import tifffile
    from scipy import ndimage

    def finer(image):
        # coarse pixel i covers fine pixels n i .. n i + n - 1: its centre is at n i + (n - 1) / 2
        y, x = ((np.arange(k * n) - (n - 1) / 2) / n for k in image.shape)
        return ndimage.map_coordinates(image.astype(float), np.meshgrid(y, x, indexing="ij"), order=3, mode="nearest")

    shutil.copytree(exp, dst)
    toml = (dst / "experiment.toml").read_text()
    px = float(re.search(r"pixel_size_um = ([0-9.]+)", toml).group(1))
    (dst / "experiment.toml").write_text(re.sub(r"pixel_size_um = [0-9.]+", f"pixel_size_um = {px / n!r}", toml))
    for tif in dst.rglob("*.tif"):
        images = tifffile.imread(tif)
        fine = np.stack([finer(im) for im in images]) if images.ndim == 3 else finer(images)
        tifffile.imwrite(tif, np.clip(np.rint(fine), 0, 65535).astype(np.uint16))
    return dst


@pytest.mark.slow
def test_the_same_scene_on_a_4x_finer_grid_gives_the_same_xi(tmp_path):
    # A 0.3 um/px scene and the same images on a 4x finer grid (0.075 um/px, bead PSF SD ~3.3 px). At
    # that sampling the settings in px (PIV windows and high-pass, ...) used to shrink physically 4x
    # (the 2048^2 scaling scene read xi = -1.7e10, its PIV high-pass of 2 px removed the texture) and
    # the segmentation's um-sized filters cost 64x per frame. Now the px settings follow the beads'
    # PSF (sampling factor ~1.7, in run.json) and the segmentation runs binned to 0.15 um/px.
    exp = synth.write_experiment(tmp_path / "exp", seed=3, preset="tiny", conditions={"5kPa": 5.0})
    fine = _resampled(exp, tmp_path / "fine", 4)
    rows = {}
    for name, path in (("coarse", exp), ("fine", fine)):
        assert main(["run", str(path), "--out", str(tmp_path / f"{name}.out"), "-q", "--no-figures"]) == EXIT_OK
        rows[name] = reports(tmp_path / f"{name}.out").iloc[0]
        run = json.loads((tmp_path / f"{name}.out" / "run.json").read_text())
        rows[name + "_sampling"] = run["sequences"][0]["sampling"]
    assert rows["coarse_sampling"]["factor"] == 1.0
    assert rows["fine_sampling"]["factor"] > 1.4 and "piv.windows" in rows["fine_sampling"]["scaled"]
    coarse, fine_row = rows["coarse"], rows["fine"]
    # The same data: the two analyses differ only by how the stages sample it (windows rounded to 8 px,
    # the mask cut on a 2x finer working grid, beads located on blocky spots), far less than the noise
    # of the data the coarse 95% interval reflects: within a quarter of its width.
    half_width = 0.5 * (coarse["xi_high_pa_s_per_m"] - coarse["xi_low_pa_s_per_m"])
    assert abs(fine_row["xi_pa_s_per_m"] - coarse["xi_pa_s_per_m"]) < 0.5 * half_width
    assert fine_row["v1_um_per_s"] == pytest.approx(coarse["v1_um_per_s"], rel=0.03)
    assert fine_row["cell_length_um"] == pytest.approx(coarse["cell_length_um"], rel=0.01)
