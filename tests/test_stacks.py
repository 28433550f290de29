"""Multi-channel sequences: channels picked by index or name, interleaving, metadata against the TOML."""

import json
import re

import numpy as np
import pandas as pd
import pytest
import tifffile

from pipeline import synth
from pipeline.config import preset
from pipeline.errors import InputError
from pipeline.io import check_experiment, load_experiment, load_sequence
from pipeline.run import run_experiment

RNG = np.random.default_rng(2)
T, Y, X = 3, 24, 32
ACTIN = RNG.integers(0, 4000, (T, Y, X), dtype=np.uint16)
BEADS = RNG.integers(0, 4000, (T, Y, X), dtype=np.uint16)
REST = RNG.integers(0, 4000, (Y, X), dtype=np.uint16)
TOML = """track_width_um = 10.0
[channels]
{channels}
[conditions.soft]
young_modulus_kpa = 5.0
"""
PIXELS = {"PhysicalSizeX": 0.16, "PhysicalSizeY": 0.16}


def ome(path, data, axes, **meta):
    tifffile.imwrite(path, data, photometric="minisblack", metadata={"axes": axes, **meta})


def experiment(root, channels='actin = "FITC"\nbeads = "DAPI"', top="", stack_meta=None, rest=None):
    """An experiment with one sequence: an OME-TIFF stack (T, C, Y, X) with channels DAPI, FITC."""
    seq = root / "soft" / "cell1"
    seq.mkdir(parents=True)
    (root / "experiment.toml").write_text(top + TOML.format(channels=channels))
    meta = {"Channel": {"Name": ["DAPI", "FITC"]}, "TimeIncrement": 5.0, **PIXELS} if stack_meta is None else stack_meta
    ome(seq / "stack.ome.tif", np.stack([BEADS, ACTIN], axis=1), "TCYX", **meta)
    if rest is None:
        ome(seq / "rest.ome.tif", REST, "YX", **PIXELS)
    else:
        rest(seq)
    return root


def only_sequence(root):
    (info,) = load_experiment(root).sequences
    return info


def test_channels_picked_by_name_and_metadata_used(tmp_path):
    data = load_sequence(only_sequence(experiment(tmp_path / "e")))
    assert np.array_equal(data.actin, ACTIN) and np.array_equal(data.beads, BEADS)
    assert np.array_equal(data.rest, REST) and data.blank is None and data.actin.dtype == np.float32
    assert (data.acquisition.pixel_size_um, data.acquisition.frame_interval_s) == (0.16, 5.0)
    assert data.sources["pixel_size_um"].startswith("metadata of ") and "stack.ome.tif" in data.sources["pixel_size_um"]
    assert data.sources["pixel_size_um"].endswith(f"(read by tifffile {tifffile.__version__})")  # provenance
    assert data.sources["track_width_um"].endswith("experiment.toml")


def test_channels_picked_by_index(tmp_path):
    data = load_sequence(only_sequence(experiment(tmp_path / "e", channels="actin = 1\nbeads = 0")))
    assert np.array_equal(data.actin, ACTIN) and np.array_equal(data.beads, BEADS)


def test_unknown_channel_name_lists_the_file_s_channels(tmp_path):
    info = only_sequence(experiment(tmp_path / "e", channels='actin = "GFP"\nbeads = "DAPI"'))
    with pytest.raises(
        InputError,
        match=r"stack\.ome\.tif: no channel named 'GFP' \(\[channels\] actin\); "
        r"its channels are: 'DAPI', 'FITC'",
    ):
        load_sequence(info)


def test_channel_index_beyond_the_file_s_channels(tmp_path):
    info = only_sequence(experiment(tmp_path / "e", channels="actin = 2\nbeads = 0"))
    with pytest.raises(InputError, match=r"has 2 channel\(s\); \[channels\] actin = 2 is not one of 0..1"):
        load_sequence(info)


def test_a_name_for_a_file_without_channel_names_asks_for_an_index(tmp_path):
    info = only_sequence(experiment(tmp_path / "e", stack_meta=PIXELS, top="frame_interval_s = 5.0\n"))
    with pytest.raises(InputError, match=r"names no channels; give \[channels\] actin as an index \(0..1\)"):
        load_sequence(info)


def test_toml_and_metadata_within_1_percent_use_the_toml_value(tmp_path):
    data = load_sequence(only_sequence(experiment(tmp_path / "e", top="pixel_size_um = 0.1612\n")))
    assert data.acquisition.pixel_size_um == 0.1612
    assert "agrees with the metadata of" in data.sources["pixel_size_um"]


@pytest.mark.parametrize(
    "top, message",
    [
        ("pixel_size_um = 0.2\n", r"pixel size 0\.16 um in its metadata disagrees with pixel_size_um = 0\.2 in "),
        ("frame_interval_s = 4.9\n", r"frame interval 5 s in its metadata disagrees with frame_interval_s = 4\.9 in "),
    ],
)
def test_toml_and_metadata_that_disagree_are_an_error_naming_both(tmp_path, top, message):
    root = experiment(tmp_path / "e", top=top)
    with pytest.raises(InputError, match=message) as err:
        load_sequence(only_sequence(root))
    assert "stack.ome.tif" in str(err.value) and str(root / "experiment.toml") in str(err.value)


def test_a_value_in_neither_the_toml_nor_the_metadata_is_an_error(tmp_path):
    info = only_sequence(experiment(tmp_path / "e", stack_meta={"Channel": {"Name": ["DAPI", "FITC"]}, **PIXELS}))
    with pytest.raises(InputError, match="no frame interval in its metadata; give frame_interval_s"):
        load_sequence(info)


def test_separate_tiffs_still_need_the_pixel_size_in_the_toml(tmp_path):
    root = synth.write_experiment(tmp_path / "e", seed=1, preset="tiny", conditions={"soft": 5.0}, n_frames=2)
    toml = root / "experiment.toml"
    toml.write_text(toml.read_text().replace("pixel_size_um = 0.3\n", ""))
    with pytest.raises(InputError, match="missing required key"):
        load_experiment(root)


def test_interleaved_stack_is_dealt_into_channels_with_one_channel_s_interval(tmp_path):
    def planes(seq):  # actin, beads, actin, beads, ... with time stamps; rest as one cycle (2 planes)
        ome(
            seq / "stack.ome.tif",
            np.stack([ACTIN, BEADS], axis=1).reshape(2 * T, Y, X),
            "TYX",
            **PIXELS,
            Plane={"DeltaT": [0.0, 0.4, 5.0, 5.4, 10.0, 10.4]},
        )
        ome(seq / "rest.ome.tif", np.stack([ACTIN[0], REST]), "TYX", **PIXELS)

    root = experiment(tmp_path / "e", channels="actin = 0\nbeads = 1\ninterleaved = 2", rest=planes)
    (root / "soft" / "cell1" / "stack.ome.tif").unlink()
    planes(root / "soft" / "cell1")
    data = load_sequence(only_sequence(root))
    assert np.array_equal(data.actin, ACTIN) and np.array_equal(data.beads, BEADS) and np.array_equal(data.rest, REST)
    assert data.acquisition.frame_interval_s == 5.0  # between frames of one channel, not between planes


def test_interleaved_stack_of_an_odd_number_of_planes_is_refused(tmp_path):
    root = experiment(tmp_path / "e", channels="actin = 0\nbeads = 1\ninterleaved = 2")
    ome(root / "soft" / "cell1" / "stack.ome.tif", ACTIN, "TYX", **PIXELS, TimeIncrement=2.5)
    with pytest.raises(InputError, match="3 planes are not a whole number of 2-channel cycles"):
        load_sequence(only_sequence(root))


def test_one_channel_stack_without_interleaving_says_how_to_declare_it(tmp_path):
    root = experiment(tmp_path / "e")
    ome(root / "soft" / "cell1" / "stack.ome.tif", ACTIN, "TYX", **PIXELS, TimeIncrement=2.5)
    with pytest.raises(InputError, match=r"holds one channel.*interleaved = 2"):
        load_sequence(only_sequence(root))


def test_rest_image_with_channels_is_picked_by_name(tmp_path):
    def rest(seq):
        ome(seq / "rest.ome.tif", np.stack([REST, ACTIN[0]]), "CYX", Channel={"Name": ["DAPI", "FITC"]}, **PIXELS)

    data = load_sequence(only_sequence(experiment(tmp_path / "e", rest=rest)))
    assert np.array_equal(data.rest, REST)


def test_rest_image_of_another_pixel_size_is_refused(tmp_path):
    def rest(seq):
        ome(seq / "rest.ome.tif", REST, "YX", PhysicalSizeX=0.32, PhysicalSizeY=0.32)

    with pytest.raises(
        InputError,
        match=r"rest\.ome\.tif: pixel size 0\.32 um in its metadata differs from that "
        r"of .*stack\.ome\.tif \(0\.16 um\)",
    ):
        load_sequence(only_sequence(experiment(tmp_path / "e", rest=rest)))


def test_rest_image_with_time_points_is_refused(tmp_path):
    def rest(seq):
        ome(seq / "rest.ome.tif", BEADS, "TYX", **PIXELS)

    with pytest.raises(InputError, match=r"rest\.ome\.tif: holds 3 time points; expected one plane"):
        load_sequence(only_sequence(experiment(tmp_path / "e", rest=rest)))


def test_missing_rest_image_and_mixed_layouts_are_named(tmp_path):
    root = experiment(tmp_path / "e")
    seq = root / "soft" / "cell1"
    (seq / "rest.ome.tif").unlink()
    with pytest.raises(InputError, match=r"no rest\.<ext> file"):
        load_sequence(only_sequence(root))
    ome(seq / "rest.ome.tif", REST, "YX")
    tifffile.imwrite(seq / "actin.tif", ACTIN)
    with pytest.raises(InputError, match=r"holds a stack file and separate TIFFs \(actin\.tif\)"):
        load_sequence(only_sequence(root))


def test_truncated_stack_is_reported(tmp_path):
    root = experiment(tmp_path / "e")
    path = root / "soft" / "cell1" / "stack.ome.tif"
    path.write_bytes(path.read_bytes()[:5000])
    with pytest.raises(InputError, match=r"stack\.ome\.tif: unreadable or truncated TIFF"):
        load_sequence(only_sequence(root))


def test_czi_stack_sequence_is_read_through_bioio(tmp_path):
    pytest.importorskip("bioio_czi", reason="the optional extra is not installed (pip install -e '.[formats]')")
    from test_readers import write_czi

    root = experiment(tmp_path / "e", top="frame_interval_s = 5.0\n")
    seq = root / "soft" / "cell1"
    (seq / "stack.ome.tif").unlink()
    write_czi(seq / "stack.czi", np.stack([BEADS, ACTIN], axis=1), ("DAPI", "FITC"), 0.16)
    data = load_sequence(only_sequence(root))
    assert np.array_equal(data.actin, ACTIN) and np.array_equal(data.beads, BEADS)
    assert data.acquisition.pixel_size_um == pytest.approx(0.16, rel=1e-9)
    assert "stack.czi" in data.sources["pixel_size_um"] and data.sources["frame_interval_s"].endswith("experiment.toml")
    # the plugin that read the metadata, with its version
    assert re.search(r"\(read by bioio \d[^,]*, bioio-czi \d", data.sources["pixel_size_um"])


@pytest.mark.parametrize(
    "channels, message",
    [
        ('actin = "FITC"', "needs 'beads'"),
        ("actin = 0\nbeads = 0", "same channel"),
        ("actin = -1\nbeads = 0", "must be a channel index"),
        ("actin = 0\nbeads = 1\ninterleaved = true", "interleaved is the number of channels"),
        ('actin = "FITC"\nbeads = "DAPI"\ninterleaved = 2', "positions in the cycle"),
        ("actin = 0\nbeads = 1\ncolour = 2", "unknown key"),
    ],
)
def test_bad_channels_table_is_refused_with_the_toml_named(tmp_path, channels, message):
    root = experiment(tmp_path / "e", channels=channels)
    with pytest.raises(InputError, match=message) as err:
        load_experiment(root)
    assert str(root / "experiment.toml") in str(err.value)


# --- the same experiment in every layout -----------------------------------------------------------

LAYOUTS = [("ome-tiff", False), ("imagej", False), ("ome-tiff", True), ("imagej", True)]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """One small synthetic experiment written in every layout (3 frames, one sequence)."""
    root = tmp_path_factory.mktemp("layouts")
    return {
        (layout, inter): synth.write_experiment(
            root / f"{layout}-{inter}",
            seed=3,
            preset="tiny",
            conditions={"8kPa": 8.0},
            n_frames=3,
            layout=layout,
            interleaved=inter,
        )
        for layout, inter in [("separate", False), *LAYOUTS]
    }


@pytest.mark.parametrize("layout, interleaved", LAYOUTS)
def test_every_layout_loads_the_same_images_and_acquisition(written, layout, interleaved):
    ref = load_sequence(only_sequence(written["separate", False]))
    data = load_sequence(only_sequence(written[layout, interleaved]))
    for name in ("actin", "beads", "rest", "blank"):
        assert np.array_equal(getattr(data, name), getattr(ref, name)), name
    assert data.acquisition == ref.acquisition
    assert "metadata of" in data.sources["pixel_size_um"] and "metadata of" in data.sources["frame_interval_s"]


@pytest.fixture(scope="module")
def report(written):
    """The report of one layout's run (computed once per layout)."""
    done = {}

    def get(key):
        if key not in done:
            exp = load_experiment(written[key])
            run_experiment(exp, exp.settings(preset("fast")), written[key] / "results")
            done[key] = written[key] / "results"
        return pd.read_csv(done[key] / "reports" / "8kPa.csv").drop(columns="seconds", errors="ignore"), done[
            key
        ] / "run.json"

    return get


# One multi-channel layout runs by default (ImageJ metadata, channel indices, interleaving: the others'
# images and acquisition are shown identical above); all of them with -m slow.
@pytest.mark.parametrize(
    "layout, interleaved", [pytest.param(*k, marks=[] if k == ("imagej", True) else pytest.mark.slow) for k in LAYOUTS]
)
def test_every_layout_gives_the_same_report(report, layout, interleaved):
    ref, _ = report(("separate", False))
    assert ref["status"].tolist() == ["ok"]  # a report of failures would compare equal too easily
    table, run_json = report((layout, interleaved))
    pd.testing.assert_frame_equal(table, ref)
    (seq,) = json.loads(run_json.read_text())["sequences"]
    assert seq["acquisition"]["pixel_size_um"]["value"] == 0.3
    assert seq["acquisition"]["pixel_size_um"]["source"].startswith("metadata of ")


def test_optional_keys_of_the_toml_apply_to_a_stack_sequence(tmp_path):
    root = experiment(tmp_path / "e", top="gel_thickness_um = 70.0\ntrack_angle_deg = -12.5\n")
    data = load_sequence(only_sequence(root))
    assert (data.acquisition.gel_thickness_um, data.acquisition.track_angle_deg) == (70.0, -12.5)
    assert data.sources["gel_thickness_um"] == str(root / "experiment.toml")
    assert data.acquisition.pixel_size_um == 0.16  # still from the stack's metadata


def test_check_validates_the_channels_and_the_metadata_of_stacks(tmp_path):
    root = experiment(tmp_path / "e", channels='actin = "GFP"\nbeads = "DAPI"', top="pixel_size_um = 0.2\n")
    _, problems, _ = check_experiment(root, preset("fast"))
    assert len(problems) == 1 and "no channel named 'GFP'" in problems[0]
    (root / "experiment.toml").write_text((root / "experiment.toml").read_text().replace("GFP", "FITC"))
    _, problems, _ = check_experiment(root, preset("fast"))
    assert len(problems) == 1 and "disagrees with pixel_size_um = 0.2" in problems[0]


def test_check_and_load_warn_of_an_implausible_pixel_size_in_the_metadata(tmp_path):
    # 0.01 um: below the plausible 0.02-5 um, but not by the factor that would call it a unit slip
    small = {"PhysicalSizeX": 0.01, "PhysicalSizeY": 0.01}
    root = experiment(
        tmp_path / "e",
        stack_meta={"Channel": {"Name": ["DAPI", "FITC"]}, "TimeIncrement": 5.0, **small},
        rest=lambda seq: ome(seq / "rest.ome.tif", REST, "YX", **small),
    )
    _, problems, warnings = check_experiment(root, preset("fast"))
    assert problems == []
    (warning,) = warnings
    assert "stack.ome.tif" in warning and "pixel_size_um = 0.01 is outside the plausible range" in warning
    assert load_sequence(only_sequence(root)).warnings == (warning,)


def test_a_stack_without_a_channels_table_is_refused_listing_its_channels(tmp_path):
    root = experiment(tmp_path / "e")
    toml = root / "experiment.toml"
    toml.write_text(toml.read_text().replace('[channels]\nactin = "FITC"\nbeads = "DAPI"\n', ""))
    with pytest.raises(
        InputError,
        match=r"cell1: a multi-channel sequence needs a \[channels\] table in .*"
        r"experiment\.toml .*; stack\.ome\.tif has channels 'DAPI', 'FITC'$",
    ):
        load_sequence(only_sequence(root))
    ome(root / "soft" / "cell1" / "stack.ome.tif", np.stack([BEADS, ACTIN], axis=1), "TCYX", **PIXELS)
    with pytest.raises(InputError, match=r"stack\.ome\.tif has 2 unnamed channels \(give their indices"):
        load_sequence(only_sequence(root))
