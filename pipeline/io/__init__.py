"""The experiment on disk: discovery, validation, loading and atomic writes.

The public names are re-exported here; import them from :mod:`pipeline.io`.
"""

from .experiment import (
    ACQUISITION_KEYS,
    ACTIN,
    BEADS,
    BLANK,
    EXPERIMENT_FILE,
    IGNORED_FOLDERS,
    REST,
    SEQUENCE_FILE,
    Experiment,
    SequenceData,
    SequenceInfo,
    atomic_path,
    load_experiment,
    load_sequence,
    read_tiff,
    save_figure,
    write_csv,
    write_json,
)

__all__ = [
    "ACQUISITION_KEYS", "ACTIN", "BEADS", "BLANK", "EXPERIMENT_FILE", "IGNORED_FOLDERS", "REST", "SEQUENCE_FILE",
    "Experiment", "SequenceData", "SequenceInfo", "atomic_path", "load_experiment", "load_sequence", "read_tiff",
    "save_figure", "write_csv", "write_json",
]
