"""Settings: presets, overrides from TOML and the command line, and their errors."""

import dataclasses
import re
import typing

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


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"pivv": {"method": "x"}}, "unknown settings section 'pivv'"),
        ({"piv": {"nope": 1}}, "unknown setting 'nope'"),
        ({"piv": 3}, "must be a table"),
    ],
)
def test_bad_overrides_name_the_culprit(overrides, message):
    with pytest.raises(InputError, match=message):
        apply_overrides(Settings(), overrides, where="here")


def test_set_values_are_read_as_toml_with_bare_words_as_strings():
    assert _parse_set(["piv.windows=[64, 32]", "fit.n_bins=20", "piv.method=farneback"]) == {
        "piv": {"windows": [64, 32], "method": "farneback"},
        "fit": {"n_bins": 20},
    }


def test_malformed_set_is_refused():
    with pytest.raises(PipelineError, match="expected STAGE.KEY=VALUE"):
        _parse_set(["windows=3"])


def test_max_frames_below_two_is_refused_when_the_settings_are_built():
    with pytest.raises(InputError, match="max_frames must be at least 2"):
        apply_overrides(Settings(), {"sequence": {"max_frames": 1}})


# --- every setting is checked against its type when the settings are built ---


def _enumerated_settings():
    """(section, field, allowed values) of every Literal-typed setting."""
    out = []
    for section in dataclasses.fields(Settings):
        hints = typing.get_type_hints(type(getattr(Settings(), section.name)))
        for name, tp in hints.items():
            if typing.get_origin(tp) is typing.Literal:
                out.append((section.name, name, typing.get_args(tp)))
    return out


ENUMERATED = _enumerated_settings()


def test_the_enumerated_settings_are_declared_as_literals():
    names = {f"{s}.{n}" for s, n, _ in ENUMERATED}
    assert {
        "registration.method",
        "beads.refine",
        "beads.outlier_rule",
        "beads.field_order",
        "mask.threshold",
        "piv.method",
        "piv.sig2noise_method",
        "piv.mask_mode",
        "fit.model",
    } <= names


@pytest.mark.parametrize("section, name, allowed", ENUMERATED, ids=[f"{s}.{n}" for s, n, _ in ENUMERATED])
def test_every_enumerated_setting_takes_its_values_and_refuses_others_naming_them(section, name, allowed):
    for value in allowed:
        assert getattr(getattr(apply_overrides(Settings(), {section: {name: value}}), section), name) == value
    bad = "bogus" if isinstance(allowed[0], str) else 99
    with pytest.raises(InputError) as info:
        apply_overrides(Settings(), {section: {name: bad}}, where="--set")
    message = str(info.value)
    assert message.startswith(f"--set: {section}.{name} must be one of") and repr(bad) in message
    assert all(repr(v) in message for v in allowed)


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"piv": {"windows": 64}}, "piv.windows must be a list of integers or none; got 64"),
        ({"piv": {"windows": [64, 32.5]}}, "piv.windows must be a list of integers"),
        ({"piv": {"windows": []}}, "piv.windows must be a non-empty list"),
        ({"piv": {"overlap": "half"}}, "piv.overlap must be a number; got 'half'"),
        ({"beads": {"diameter_px": 7.5}}, "beads.diameter_px must be an integer or none"),
        ({"fit": {"n_bootstrap": True}}, "fit.n_bootstrap must be an integer; got True"),
        ({"mask": {"half_level": 1}}, "mask.half_level must be true or false; got 1"),
        ({"beads": {"field_order": True}}, "beads.field_order must be one of 1, 2; got True"),
    ],
)
def test_a_value_of_the_wrong_type_is_refused_naming_the_setting(overrides, message):
    with pytest.raises(InputError, match=re.escape(message)):
        apply_overrides(Settings(), overrides)


def test_values_are_coerced_to_the_type_of_their_setting():
    new = apply_overrides(
        Settings(),
        {
            "piv": {"overlap": 1, "windows": [64, 32.0]},
            "beads": {"diameter_px": 7.0},
            "mask": {"min_neck_ratio": "none"},
        },
    )
    assert new.piv.overlap == 1.0 and type(new.piv.overlap) is float
    assert new.piv.windows == (64, 32) and all(type(w) is int for w in new.piv.windows)
    assert new.beads.diameter_px == 7 and type(new.beads.diameter_px) is int
    assert new.mask.min_neck_ratio is None


def test_direct_construction_is_checked_too():
    from pipeline.config import PIVSettings

    with pytest.raises(InputError, match="piv.method must be one of 'openpiv', 'farneback', 'dis'; got 'pivlab'"):
        PIVSettings(method="pivlab")


@pytest.mark.parametrize("where", ["--set", "toml"])
def test_a_bad_setting_exits_2_before_any_sequence_runs(where, tmp_path, capsys):
    from conftest import TOML, make_experiment

    from pipeline.cli import EXIT_INVALID, main

    toml = TOML + ('\n[settings.fit]\nmodel = "dynamic"\n' if where == "toml" else "")
    root = make_experiment(tmp_path / "exp", toml=toml)
    extra = ["--set", "fit.model=dynamic"] if where == "--set" else []
    assert main(["run", str(root), "-q", *extra]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert "fit.model must be one of 'auto', 'static', 'motile'; got 'dynamic'" in err and "Traceback" not in err
    assert not (root / "results").exists()  # nothing ran


def test_translation_significance_is_a_setting_recorded_with_the_others():
    assert Settings().fit.translation_significance == 3.0
    assert Settings().to_dict()["fit"]["translation_significance"] == 3.0
