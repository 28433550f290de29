"""The input contract: what a valid experiment is, and the message for each kind of bad input."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import tifffile
from conftest import TOML, make_experiment

from pipeline.config import Settings
from pipeline.errors import InputError
from pipeline.io import check_experiment, load_experiment, load_sequence, prepare_output_dir, read_tiff, write_csv


def test_valid_experiment_is_discovered_with_its_metadata(tmp_path):
    exp = load_experiment(make_experiment(tmp_path / "exp"))
    assert exp.conditions == ("soft",)
    (seq,) = exp.sequences
    assert (seq.condition, seq.name) == ("soft", "cell1")
    assert seq.acquisition.young_modulus_kpa == 5.0 and seq.acquisition.pixel_size_um == 0.2
    data = load_sequence(seq)
    assert data.actin.shape == (3, 32, 40) and data.rest.shape == (32, 40) and data.blank is None
    assert data.actin.dtype == np.float32


def test_sequence_toml_overrides_acquisition_keys(tmp_path):
    root = make_experiment(tmp_path / "exp")
    (root / "soft" / "cell1" / "sequence.toml").write_text("track_width_um = 7.5\n")
    (seq,) = load_experiment(root).sequences
    assert seq.acquisition.track_width_um == 7.5 and seq.acquisition.frame_interval_s == 5.0


def test_gel_thickness_is_optional_and_may_be_given_at_every_level(tmp_path):
    root = make_experiment(tmp_path / "exp")
    (seq,) = load_experiment(root).sequences
    assert seq.acquisition.gel_thickness_um is None  # absent: semi-infinite gel
    root = make_experiment(tmp_path / "top", toml="gel_thickness_um = 70\n" + TOML)
    assert load_experiment(root).sequences[0].acquisition.gel_thickness_um == 70.0
    root = make_experiment(
        tmp_path / "cond", toml=TOML.replace("[conditions.soft]", "[conditions.soft]\ngel_thickness_um = 25.0")
    )
    assert load_experiment(root).sequences[0].acquisition.gel_thickness_um == 25.0
    (root / "soft" / "cell1" / "sequence.toml").write_text("gel_thickness_um = 12.5\n")
    assert load_experiment(root).sequences[0].acquisition.gel_thickness_um == 12.5


@pytest.mark.parametrize(
    "value, message",
    [
        ("-10", "'gel_thickness_um' must be positive"),
        ("0", "'gel_thickness_um' must be positive"),
        ('"thin"', "'gel_thickness_um' must be a number"),
    ],
)
def test_bad_gel_thickness_is_named_in_the_message(tmp_path, value, message):
    root = make_experiment(tmp_path / "exp", toml=f"gel_thickness_um = {value}\n" + TOML)
    with pytest.raises(InputError, match=message):
        load_experiment(root)


def test_bead_layer_is_optional_may_be_zero_and_is_checked(tmp_path):
    root = make_experiment(tmp_path / "exp")
    assert load_experiment(root).sequences[0].acquisition.bead_layer_um is None  # absent: beads on the surface
    root = make_experiment(tmp_path / "zero", toml="bead_layer_um = 0\n" + TOML)
    assert load_experiment(root).sequences[0].acquisition.bead_layer_um == 0.0
    root = make_experiment(tmp_path / "top", toml="bead_layer_um = 0.3\n" + TOML)
    (root / "soft" / "cell1" / "sequence.toml").write_text("bead_layer_um = 0.5\n")
    assert load_experiment(root).sequences[0].acquisition.bead_layer_um == 0.5
    for value, message in [("-0.1", "'bead_layer_um' must be 0 or positive"), ('"top"', "must be a number")]:
        bad = make_experiment(tmp_path / f"bad{len(value)}", toml=f"bead_layer_um = {value}\n" + TOML)
        with pytest.raises(InputError, match=message):
            load_experiment(bad)
    # 800 um is a unit slip (nm typed as um?), 8 um only implausible (a warning on the sequence)
    with pytest.raises(InputError, match="bead_layer_um = 800 is not plausible"):
        load_experiment(make_experiment(tmp_path / "slip", toml="bead_layer_um = 800\n" + TOML))
    (seq,) = load_experiment(make_experiment(tmp_path / "deep", toml="bead_layer_um = 8\n" + TOML)).sequences
    assert any("bead_layer_um = 8 is outside the plausible range" in w for w in seq.warnings)


def test_results_folder_is_not_a_condition(tmp_path):
    root = make_experiment(tmp_path / "exp")
    (root / "results").mkdir()
    assert load_experiment(root).conditions == ("soft",)


@pytest.mark.parametrize(
    "toml, message",
    [
        (TOML.replace("pixel_size_um = 0.2\n", ""), "missing required key(s) pixel_size_um"),
        (TOML.replace("frame_interval_s = 5.0", "frame_interval_s = -5.0"), "'frame_interval_s' must be positive"),
        (TOML.replace("young_modulus_kpa = 5.0", "young_modulus_kpa = 0"), "'young_modulus_kpa' must be positive"),
        (TOML.replace("track_width_um = 10.0", 'track_width_um = "wide"'), "'track_width_um' must be a number"),
        (TOML.replace("[conditions.soft]", "[conditions.hard]"), "folder(s) soft not declared"),
        (TOML + "[conditions.stiff]\nyoung_modulus_kpa = 28.0\n", "condition(s) stiff have no folder"),
        ("colour = 1\n" + TOML, "unknown key(s) colour"),
        (TOML + "pixel_size = 3\n", "[conditions.soft] has unknown key(s) pixel_size"),
        ("pixel_size_um = = 1", "not valid TOML"),
    ],
)
def test_bad_metadata_is_named_in_the_message(tmp_path, toml, message):
    root = make_experiment(tmp_path / "exp", toml=toml)
    with pytest.raises(InputError) as err:
        load_experiment(root)
    assert str(root) in str(err.value)  # the message names the file or folder at fault
    assert message in str(err.value)


def test_missing_experiment_toml(tmp_path):
    (tmp_path / "exp").mkdir()
    with pytest.raises(InputError, match="experiment.toml: file not found"):
        load_experiment(tmp_path / "exp")


def test_missing_image_names_the_file(tmp_path):
    root = make_experiment(tmp_path / "exp")
    (root / "soft" / "cell1" / "beads_rest.tif").unlink()
    (seq,) = load_experiment(root).sequences
    with pytest.raises(InputError, match=r"beads_rest\.tif: file not found"):
        load_sequence(seq)


def test_truncated_tiff_is_reported_as_such(tmp_path):
    root = make_experiment(tmp_path / "exp")
    path = root / "soft" / "cell1" / "actin.tif"
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 3])
    (seq,) = load_experiment(root).sequences
    with pytest.raises(InputError, match=r"actin\.tif: unreadable or truncated TIFF"):
        load_sequence(seq)


def test_not_a_tiff_is_reported(tmp_path):
    path = tmp_path / "x.tif"
    path.write_text("hello")
    with pytest.raises(InputError, match="unreadable or truncated TIFF"):
        read_tiff(path, 2)


def test_single_frame_sequence_is_refused(tmp_path):
    path = tmp_path / "actin.tif"
    tifffile.imwrite(path, np.zeros((1, 8, 8), np.uint16))
    with pytest.raises(InputError, match="at least 2 frames"):
        read_tiff(path, 3)


def test_disagreeing_frame_counts_are_refused(tmp_path):
    root = make_experiment(tmp_path / "exp")
    tifffile.imwrite(root / "soft" / "cell1" / "beads.tif", np.zeros((2, 32, 40), np.uint16))
    (seq,) = load_experiment(root).sequences
    with pytest.raises(InputError, match="must have the same frames and size"):
        load_sequence(seq)


def test_rest_image_of_another_size_is_refused(tmp_path):
    root = make_experiment(tmp_path / "exp")
    tifffile.imwrite(root / "soft" / "cell1" / "beads_rest.tif", np.zeros((30, 40), np.uint16))
    (seq,) = load_experiment(root).sequences
    with pytest.raises(InputError, match=r"beads_rest\.tif: size \(30, 40\) differs"):
        load_sequence(seq)


def test_float_and_uint8_images_are_accepted(tmp_path):
    for dtype in (np.uint8, np.float32):
        path = tmp_path / f"im_{np.dtype(dtype).name}.tif"
        tifffile.imwrite(path, np.ones((2, 5, 6), dtype))
        assert read_tiff(path, 3).shape == (2, 5, 6)


def test_inputs_are_not_modified_by_loading(tmp_path):
    root = make_experiment(tmp_path / "exp")
    files = sorted(root.rglob("*"))
    before = {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in files if p.is_file()}
    load_sequence(load_experiment(root).sequences[0])
    assert {p: (p.stat().st_mtime_ns, p.read_bytes()) for p in files if p.is_file()} == before


def test_experiment_settings_tables_override_the_preset(tmp_path):
    root = make_experiment(tmp_path / "exp", toml=TOML + '[settings.piv]\nmethod = "farneback"\n')
    exp = load_experiment(root)
    assert exp.settings(Settings()).piv.method == "farneback"


def test_unknown_setting_is_refused_with_its_name(tmp_path):
    root = make_experiment(tmp_path / "exp", toml=TOML + "[settings.piv]\nwindow = 3\n")
    exp = load_experiment(root)
    with pytest.raises(InputError, match="unknown setting 'window'"):
        exp.settings(Settings())


def test_interrupted_csv_write_leaves_the_previous_file_intact(tmp_path, monkeypatch):
    path = tmp_path / "report.csv"
    write_csv(pd.DataFrame({"a": [1, 2]}), path)
    before = path.read_text()

    def broken_to_csv(self, target, **kwargs):
        Path(target).write_text("a\n1\n")  # half written, then the run dies
        raise KeyboardInterrupt

    monkeypatch.setattr(pd.DataFrame, "to_csv", broken_to_csv)
    with pytest.raises(KeyboardInterrupt):
        write_csv(pd.DataFrame({"a": [3, 4, 5]}), path)
    assert path.read_text() == before
    assert [p.name for p in tmp_path.iterdir()] == ["report.csv"]  # no temporary file left behind


@pytest.mark.parametrize("compression", [None, "zlib"])
@pytest.mark.parametrize("keep", [0.3, 0.6, 0.9])
def test_a_stack_cut_anywhere_is_reported_truncated_not_short(tmp_path, compression, keep):
    path = tmp_path / "actin.tif"
    tifffile.imwrite(
        path,
        np.arange(4 * 64 * 64, dtype=np.uint16).reshape(4, 64, 64),
        photometric="minisblack",
        compression=compression,
    )
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(InputError, match="unreadable or truncated TIFF"):
        read_tiff(path, 3)


def test_the_track_angle_is_an_optional_acquisition_key(tmp_path):
    with_angle = TOML.replace("track_width_um = 10.0", "track_width_um = 10.0\ntrack_angle_deg = -12.5")
    root = make_experiment(tmp_path / "e", with_angle)
    info = load_experiment(root).sequences[0]
    assert info.acquisition.track_angle_deg == -12.5
    assert load_experiment(make_experiment(tmp_path / "f")).sequences[0].acquisition.track_angle_deg is None
    bad = make_experiment(tmp_path / "g", with_angle.replace("-12.5", '"left"'))
    with pytest.raises(InputError, match="track_angle_deg"):
        load_experiment(bad)


# --- plausibility, outputs, check ----------------------------------------------


def test_implausible_modulus_is_flagged_not_refused(tmp_path):
    # 5000 kPa: Pa typed as kPa is 1000x off, still within 100x of the range: a flag
    root = make_experiment(tmp_path / "exp", toml=TOML.replace("young_modulus_kpa = 5.0", "young_modulus_kpa = 5000"))
    (seq,) = load_experiment(root).sequences
    assert len(seq.warnings) == 1 and "young_modulus_kpa = 5000 is outside the plausible range" in seq.warnings[0]


def test_absurd_pixel_size_is_refused_with_its_unit(tmp_path):
    # 160 "um" per pixel: nanometres typed as micrometres
    root = make_experiment(tmp_path / "exp", toml=TOML.replace("pixel_size_um = 0.2", "pixel_size_um = 1600"))
    with pytest.raises(InputError, match=r"pixel_size_um = 1600 is not plausible; the value must be in micrometres"):
        load_experiment(root)


def test_output_folder_inside_the_experiment_is_not_a_condition(tmp_path):
    root = make_experiment(tmp_path / "exp")
    out = prepare_output_dir(root / "results_fast")
    (out / "summary.csv").write_text("x\n")
    assert load_experiment(root).conditions == ("soft",)


def test_a_declared_condition_without_sequences_is_listed_as_empty(tmp_path):
    root = make_experiment(tmp_path / "exp", toml=TOML + "[conditions.stiff]\nyoung_modulus_kpa = 28.0\n")
    (root / "stiff").mkdir()
    exp = load_experiment(root)
    assert exp.conditions == ("soft", "stiff") and exp.empty_conditions == ("stiff",)


def test_a_users_non_empty_folder_is_refused_as_output(tmp_path):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep me")
    with pytest.raises(InputError, match=r"not empty and not made by pipeline \(holds notes.txt\)"):
        prepare_output_dir(mine)
    assert prepare_output_dir(prepare_output_dir(tmp_path / "new")) == tmp_path / "new"  # ours: reused
    assert prepare_output_dir(mine, force=True) == mine and (mine / "notes.txt").read_text() == "keep me"


def test_outputs_are_readable_as_the_umask_allows(tmp_path):
    import os

    old = os.umask(0o022)
    try:
        write_csv(pd.DataFrame({"a": [1]}), tmp_path / "t.csv")
    finally:
        os.umask(old)
    assert (tmp_path / "t.csv").stat().st_mode & 0o777 == 0o644


def test_check_lists_every_problem_at_once(tmp_path):
    root = make_experiment(
        tmp_path / "exp", toml=TOML + "[conditions.stiff]\nyoung_modulus_kpa = 28.0\n" + "[settings.piv]\nbogus = 5\n"
    )
    (root / "stiff" / "a").mkdir(parents=True)
    (root / "stiff" / "a" / "sequence.toml").write_text("colour = 1\n")
    (root / "stray").mkdir()
    (root / "soft" / "cell1" / "beads_rest.tif").unlink()
    exp, problems, warnings = check_experiment(root, Settings())
    text = "\n".join(problems)
    assert len(problems) == 4, text
    for part in (
        "stray not declared",
        "sequence.toml: unknown key(s) colour",
        "beads_rest.tif: file not found",
        "unknown setting 'bogus'",
    ):
        assert part in text
    assert warnings == []


@pytest.mark.parametrize("compression", ["lzw", "zlib", "zstd"])
def test_compressed_tiffs_are_read(tmp_path, compression):
    root = make_experiment(tmp_path / "exp")
    seq = root / "soft" / "cell1"
    original = tifffile.imread(seq / "actin.tif")
    tifffile.imwrite(seq / "actin.tif", original, compression=compression, photometric="minisblack")
    (info,) = load_experiment(root).sequences
    np.testing.assert_array_equal(load_sequence(info).actin, original.astype(np.float32))
