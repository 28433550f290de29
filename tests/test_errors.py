"""One error vocabulary: input mistakes are ValueErrors, analysis failures RuntimeErrors, both reported to the user."""

import numpy as np
import pytest

from pipeline.errors import AnalysisError, InputError, PipelineError, check_ndim
from pipeline.stages.beads import locate_beads
from pipeline.stages.mask import segment_cell, segment_stack
from pipeline.stages.registration import estimate_drift


def test_input_errors_are_value_errors_and_analysis_errors_runtime_errors():
    assert issubclass(InputError, ValueError) and issubclass(InputError, PipelineError)
    assert issubclass(AnalysisError, RuntimeError) and issubclass(AnalysisError, PipelineError)


@pytest.mark.parametrize(
    "call",
    [
        lambda: segment_cell(np.zeros(5), pixel_size_um=0.2),
        lambda: segment_stack(np.zeros((4, 4)), pixel_size_um=0.2),
        lambda: locate_beads(np.zeros((2, 4, 4))),
        lambda: estimate_drift(np.zeros((2, 2, 4, 4)), np.zeros((4, 4))),
    ],
)
def test_an_array_of_the_wrong_shape_is_the_same_input_error_in_every_stage(call):
    with pytest.raises(InputError, match=r"must be a \((T, )?Y, X\) (image|stack), got shape"):
        call()


def test_check_ndim_converts_and_names_the_array():
    out = check_ndim([[1, 2]], 2, "a rest image", dtype=np.float32)
    assert out.dtype == np.float32 and out.shape == (1, 2)
    with pytest.raises(InputError, match=r"a rest image must be a \(Y, X\) image, got shape \(1, 1, 2\)"):
        check_ndim([[[1, 2]]], 2, "a rest image")
