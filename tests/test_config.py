"""Settings: presets, overrides from TOML and the command line, and their errors."""

import dataclasses

import pytest

from pipeline.cli import _parse_set
from pipeline.config import PRESETS, Settings, apply_overrides, preset
from pipeline.errors import InputError, PipelineError


def test_balanced_is_a_preset_and_every_preset_builds():
    assert "balanced" in PRESETS
    for name in PRESETS:
        assert isinstance(preset(name), Settings)


def test_unknown_preset_is_refused():
    with pytest.raises(InputError, match="unknown preset 'slow'"):
        preset("slow")


def test_overrides_replace_only_the_named_keys():
    base = Settings()
    new = apply_overrides(base, {"piv": {"method": "farneback"}, "fit": {"n_bins": 20}})
    assert new.piv.method == "farneback" and new.fit.n_bins == 20
    assert new.beads == base.beads
    assert dataclasses.replace(new.piv, method=base.piv.method) == base.piv


def test_list_values_become_tuples_so_settings_stay_hashable():
    new = apply_overrides(Settings(), {"piv": {"windows": [64, 32]}})
    assert new.piv.windows == (64, 32)
    hash(new)


@pytest.mark.parametrize("overrides, message", [
    ({"pivv": {"method": "x"}}, "unknown settings section 'pivv'"),
    ({"piv": {"nope": 1}}, "unknown setting 'nope'"),
    ({"piv": 3}, "must be a table"),
])
def test_bad_overrides_name_the_culprit(overrides, message):
    with pytest.raises(InputError, match=message):
        apply_overrides(Settings(), overrides, where="here")


def test_set_values_are_read_as_toml_with_bare_words_as_strings():
    assert _parse_set(["piv.windows=[64, 32]", "fit.n_bins=20", "piv.method=farneback"]) == {
        "piv": {"windows": [64, 32], "method": "farneback"}, "fit": {"n_bins": 20}}


def test_malformed_set_is_refused():
    with pytest.raises(PipelineError, match="expected STAGE.KEY=VALUE"):
        _parse_set(["windows=3"])


def test_max_frames_below_two_is_refused_when_the_settings_are_built():
    with pytest.raises(InputError, match="max_frames must be at least 2"):
        apply_overrides(Settings(), {"sequence": {"max_frames": 1}})
