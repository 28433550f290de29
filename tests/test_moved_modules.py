"""Old import paths of the modules moved under pipeline.stages / pipeline.report stay one release."""

import importlib
import pickle
import sys
import warnings

import pytest

from pipeline._moved import MOVED


@pytest.mark.parametrize("old", sorted(MOVED))
def test_an_old_import_path_gives_the_moved_module_with_a_deprecation_warning(old):
    new = importlib.import_module(MOVED[old])
    sys.modules.pop(old, None)  # an earlier test may have imported it
    with pytest.warns(DeprecationWarning, match=MOVED[old]):
        module = importlib.import_module(old)
    assert module is new
    assert module.__name__ == MOVED[old] and module.__spec__.name == MOVED[old]


def test_from_import_of_an_old_path_and_pickling_use_the_new_home():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        from pipeline.mask import segment_cell
    assert segment_cell.__module__ == "pipeline.stages.mask"
    assert pickle.loads(pickle.dumps(segment_cell)) is segment_cell
