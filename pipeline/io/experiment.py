"""The experiment on disk: discovery, validation, loading, and atomic writes.

Layouts read here (see the README's "Input contract"), chosen per sequence::

    EXP/experiment.toml
    EXP/<condition>/<sequence>/sequence.toml    optional overrides
    separate single-channel TIFFs:
    EXP/<condition>/<sequence>/actin.tif        (T, Y, X)
    EXP/<condition>/<sequence>/beads.tif        (T, Y, X)
    EXP/<condition>/<sequence>/beads_rest.tif   (Y, X)
    EXP/<condition>/<sequence>/actin_blank.tif  (Y, X), optional
    or multi-channel files (see :mod:`pipeline.io.stacks`, read by :mod:`pipeline.io.readers`):
    EXP/<condition>/<sequence>/stack.<ext>      (T, C, Y, X), channels named in [channels]
    EXP/<condition>/<sequence>/rest.<ext>       (C, Y, X) or (Y, X)
    EXP/<condition>/<sequence>/blank.<ext>      (C, Y, X) or (Y, X), optional

Every problem is raised as :class:`~pipeline.errors.InputError` with a message
naming the file and what is wrong. Inputs are only ever opened for reading.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import secrets
import shutil
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping

import numpy as np

from ..config import Acquisition, Channels, Settings, apply_overrides, check_plausible
from ..errors import InputError
from . import stacks
from .readers import open_tiff

log = logging.getLogger(__name__)

EXPERIMENT_FILE = "experiment.toml"
SEQUENCE_FILE = "sequence.toml"
ACTIN, BEADS, REST, BLANK = "actin.tif", "beads.tif", "beads_rest.tif", "actin_blank.tif"
#: Folders inside an experiment that are never conditions.
IGNORED_FOLDERS = {"results"}
#: Written into every folder the pipeline creates for its outputs: such a
#: folder is never taken for a condition, and may be written into again.
OUTPUT_MARKER = ".pipeline-output"
ACQUISITION_KEYS = ("pixel_size_um", "frame_interval_s", "track_width_um", "young_modulus_kpa")
#: Optional metadata (top level, per condition or per sequence); absent: None.
#: gel_thickness_um absent means a semi-infinite gel.
OPTIONAL_KEYS = ("gel_thickness_um",)
#: Optional metadata that may be 0: bead_layer_um absent or 0 means every
#: bead on the gel's surface.
NON_NEGATIVE_KEYS = ("bead_layer_um",)
#: The acquisition keys checked against their plausible ranges.
METADATA_KEYS = ACQUISITION_KEYS + OPTIONAL_KEYS + NON_NEGATIVE_KEYS
#: Optional signed acquisition keys (any finite number).
OPTIONAL_ACQUISITION_KEYS = ("track_angle_deg",)
#: Every acquisition key a TOML file (top level, condition table, sequence.toml) may set.
TOML_KEYS = METADATA_KEYS + OPTIONAL_ACQUISITION_KEYS
#: Acquisition keys a multi-channel file's metadata may give instead of the TOML.
FILE_METADATA_KEYS = ("pixel_size_um", "frame_interval_s")


@dataclass(frozen=True)
class SequenceInfo:
    """One sequence of an experiment, found on disk but not yet loaded."""

    condition: str
    name: str
    path: Path
    #: Acquisition values the TOML files give: key -> (value, the file that sets it).
    declared: Mapping[str, tuple[float, Path]]
    #: The channels of its multi-channel files; None for separate single-channel TIFFs.
    channels: Channels | None = None
    #: Acquisition values outside their plausible range (flagged in the report).
    warnings: tuple[str, ...] = ()

    @property
    def acquisition(self) -> Acquisition:
        """The acquisition as the TOML files give it.

        Complete for separate TIFFs; a multi-channel sequence may leave the
        pixel size and the frame interval to its file's metadata, and then
        only :attr:`SequenceData.acquisition` (after loading) has them.
        """
        missing = [k for k in ACQUISITION_KEYS if k not in self.declared]
        if missing:
            raise InputError(
                f"{self.path}: {', '.join(missing)} come(s) from the images' metadata; load the sequence to know them"
            )
        return Acquisition(**{k: v for k, (v, _) in self.declared.items()})


@dataclass(frozen=True)
class Experiment:
    """A validated experiment: its metadata and its sequences."""

    path: Path
    conditions: tuple[str, ...]
    sequences: tuple[SequenceInfo, ...]
    #: ``[settings.<stage>]`` tables of experiment.toml, applied over the preset.
    settings_overrides: Mapping[str, Mapping[str, Any]]

    @property
    def empty_conditions(self) -> tuple[str, ...]:
        """Declared conditions whose folder holds no sequence."""
        full = {s.condition for s in self.sequences}
        return tuple(c for c in self.conditions if c not in full)

    def settings(self, base: Settings) -> Settings:
        """``base`` with this experiment's settings overrides applied."""
        return apply_overrides(base, self.settings_overrides, where=str(self.path / EXPERIMENT_FILE))


@dataclass(frozen=True)
class SequenceData:
    """The images of one sequence, as float32 arrays indexed (t, y, x) or (y, x).

    ``acquisition`` holds the values the analysis uses (TOML files and image
    metadata reconciled), ``sources`` where each came from.
    """

    actin: np.ndarray
    beads: np.ndarray
    rest: np.ndarray
    blank: np.ndarray | None
    acquisition: Acquisition | None = None
    sources: Mapping[str, str] = field(default_factory=dict)
    #: Values read from the images' metadata that are outside their plausible range.
    warnings: tuple[str, ...] = ()


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        with path.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{path}: not valid TOML ({exc})") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot be read ({exc.strerror})") from None


def _positive(value: Any, key: str, where: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: '{key}' must be a number, got {value!r}")
    if not math.isfinite(value) or value <= 0:
        raise InputError(f"{where}: '{key}' must be positive, got {value!r}")
    return float(value)


def _non_negative(value: Any, key: str, where: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{where}: '{key}' must be a number, got {value!r}")
    if not math.isfinite(value) or value < 0:
        raise InputError(f"{where}: '{key}' must be 0 or positive, got {value!r}")
    return float(value)


def _finite(value: Any, key: str, where: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise InputError(f"{where}: '{key}' must be a finite number, got {value!r}")
    return float(value)


def _declared(
    values: Mapping[str, tuple[Any, Path]], where: Path, from_metadata: bool
) -> tuple[dict[str, tuple[float, Path]], tuple[str, ...]]:
    """The acquisition values of the TOML files with their file, and warnings for the implausible ones.

    ``from_metadata``: a multi-channel sequence, whose files may give the
    pixel size and the frame interval.
    """
    optional = FILE_METADATA_KEYS if from_metadata else ()
    missing = [k for k in ACQUISITION_KEYS if k not in values and k not in optional]
    if missing:
        raise InputError(f"{where}: missing required key(s) {', '.join(missing)}")
    check = {k: _finite for k in OPTIONAL_ACQUISITION_KEYS} | {k: _non_negative for k in NON_NEGATIVE_KEYS}
    checked = {k: (check.get(k, _positive)(v, k, src), src) for k, (v, src) in values.items()}
    warnings = (check_plausible(k, v, str(src)) for k, (v, src) in checked.items() if k in METADATA_KEYS)
    return checked, tuple(w for w in warnings if w)


def _channels(table: Any, where: Path) -> Channels | None:
    """The ``[channels]`` table of experiment.toml, validated."""
    if table is None:
        return None
    if not isinstance(table, dict):
        raise InputError(f"{where}: [channels] must be a table (actin = ..., beads = ...)")
    unknown = set(table) - {"actin", "beads", "interleaved"}
    if unknown:
        raise InputError(f"{where}: [channels] has unknown key(s) {', '.join(sorted(unknown))}")
    for role in ("actin", "beads"):
        spec = table.get(role)
        if spec is None:
            raise InputError(f"{where}: [channels] needs '{role}' (a channel index or name)")
        if (
            isinstance(spec, bool)
            or not isinstance(spec, (int, str))
            or spec == ""
            or (isinstance(spec, int) and spec < 0)
        ):
            raise InputError(
                f"{where}: [channels] {role} must be a channel index (0, 1, ...) or a channel name, got {spec!r}"
            )
    n = table.get("interleaved", 1)
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(
            f"{where}: [channels] interleaved is the number of channels that alternate in time (e.g. 2), got {n!r}"
        )
    if n > 1 and not all(isinstance(table[r], int) for r in ("actin", "beads")):
        raise InputError(
            f"{where}: with [channels] interleaved, actin and beads are positions in the cycle (0..{n - 1}), not names"
        )
    if table["actin"] == table["beads"]:
        raise InputError(f"{where}: [channels] actin and beads are the same channel ({table['actin']!r})")
    return Channels(table["actin"], table["beads"], n)


def is_output_dir(path: Path) -> bool:
    """Whether ``path`` is a folder the pipeline made for its outputs."""
    return path.name in IGNORED_FOLDERS or (path / OUTPUT_MARKER).exists()


def check_output_dir(path: str | os.PathLike) -> None:
    """Refuse an output folder that holds something pipeline did not write.

    A folder that does not exist, is empty (empty sub-folders allowed), or carries :data:`OUTPUT_MARKER`
    (an earlier output of the pipeline) or a ``run.json`` (one of an older
    version) passes.

    Raises
    ------
    InputError
        ``path`` is a file, or a non-empty folder not made by the pipeline
        (the message lists what is in it, which could be replaced).
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise InputError(f"{out}: exists and is not a folder")
    if not out.is_dir() or (out / OUTPUT_MARKER).exists() or (out / "run.json").exists():
        return
    # folders without any file in them hold nothing to lose (a workflow engine
    # makes the folders of its jobs' outputs before the first job runs)
    present = sorted(p.name for p in out.iterdir() if not p.is_dir() or any(q.is_file() for q in p.rglob("*")))
    if present:
        shown = ", ".join(present[:8]) + (f" and {len(present) - 8} more" if len(present) > 8 else "")
        raise InputError(
            f"{out}: not empty and not made by pipeline (holds {shown}); its files could be "
            "replaced: choose another folder or pass --force"
        )


def prepare_output_dir(path: str | os.PathLike, *, force: bool = False) -> Path:
    """Create or reuse an output folder (see :func:`check_output_dir`) and mark it as pipeline's.

    Raises
    ------
    InputError
        From :func:`check_output_dir`, unless ``force``.
    """
    out = Path(path)
    if not force:
        check_output_dir(out)
    out.mkdir(parents=True, exist_ok=True)
    (out / OUTPUT_MARKER).touch()
    return out


def load_experiment(path: str | os.PathLike, *, problems: list[str] | None = None) -> Experiment:
    """Find and validate the conditions and sequences of an experiment folder.

    Parameters
    ----------
    path : path
        The experiment folder.
    problems : list, optional
        If given, the problems of single folders and sequences are appended
        to it (and those parts left out) instead of raised, so that every
        problem can be listed at once (``pipeline check``).

    Raises
    ------
    InputError
        Missing or invalid ``experiment.toml``, a missing, non-positive or
        implausible metadata value, a condition folder not declared in it
        (or declared but absent), or an experiment without any sequence.
    """

    def problem(message: str) -> None:
        if problems is None:
            raise InputError(message)
        problems.append(message)

    root = Path(path)
    if not root.is_dir():
        raise InputError(f"{root}: not a folder")
    toml_path = root / EXPERIMENT_FILE
    meta = _read_toml(toml_path)
    conditions = meta.get("conditions")
    if not isinstance(conditions, dict) or not conditions:
        raise InputError(f"{toml_path}: needs at least one [conditions.<folder>] table")
    settings = meta.get("settings", {})
    if not isinstance(settings, dict):
        raise InputError(f"{toml_path}: [settings] must be a table of [settings.<stage>] tables")
    keys = set(TOML_KEYS)
    top = {k: (v, toml_path) for k, v in meta.items() if k in keys}
    channels = _channels(meta.get("channels"), toml_path)
    unknown_top = set(meta) - keys - {"conditions", "settings", "channels", "name", "description"}
    if unknown_top:
        raise InputError(f"{toml_path}: unknown key(s) {', '.join(sorted(unknown_top))}")

    folders = sorted(
        p.name for p in root.iterdir() if p.is_dir() and not p.name.startswith(".") and not is_output_dir(p)
    )
    undeclared = [f for f in folders if f not in conditions]
    if undeclared:
        problem(f"{root}: folder(s) {', '.join(undeclared)} not declared as [conditions.<folder>] in {toml_path}")
    absent = [c for c in conditions if c not in folders]
    if absent:
        problem(f"{toml_path}: condition(s) {', '.join(absent)} have no folder in {root}")

    sequences = []
    for condition in sorted(set(conditions) - set(absent)):
        cond_meta = conditions[condition]
        if not isinstance(cond_meta, dict):
            problem(f"{toml_path}: [conditions.{condition}] must be a table")
            continue
        unknown = set(cond_meta) - keys
        if unknown:
            problem(f"{toml_path}: [conditions.{condition}] has unknown key(s) {', '.join(sorted(unknown))}")
            continue
        for seq_dir in sorted(p for p in (root / condition).iterdir() if p.is_dir() and not p.name.startswith(".")):
            try:
                values = {**top, **{k: (v, toml_path) for k, v in cond_meta.items()}}
                sequences.append(_sequence_info(condition, seq_dir, values, toml_path, channels))
            except InputError as exc:
                problem(str(exc))
    if not sequences and problems is None:
        raise InputError(f"{root}: no sequence folders found under the condition folders")
    return Experiment(root, tuple(sorted(conditions)), tuple(sequences), settings)


def _sequence_info(
    condition: str, seq_dir: Path, values: dict[str, tuple[Any, Path]], toml_path: Path, channels: Channels | None
) -> SequenceInfo:
    """One sequence's acquisition: the experiment's values (with their file) under its sequence.toml."""
    where = toml_path
    if (seq_dir / SEQUENCE_FILE).exists():
        where = seq_dir / SEQUENCE_FILE
        override = _read_toml(where)
        unknown = set(override) - set(TOML_KEYS)
        if unknown:
            raise InputError(f"{where}: unknown key(s) {', '.join(sorted(unknown))}")
        values = {**values, **{k: (v, where) for k, v in override.items()}}
    stacked = stacks.has_stack(seq_dir)
    declared, warnings = _declared(values, where, stacked)
    return SequenceInfo(condition, seq_dir.name, seq_dir, declared, channels if stacked else None, warnings)


def read_tiff(path: Path, ndim: int) -> np.ndarray:
    """Read a TIFF as float32 with ``ndim`` dimensions (singleton axes dropped).

    Raises
    ------
    InputError
        Missing, unreadable or truncated file, or the wrong number of
        dimensions.
    """
    with open_tiff(path) as tif:
        data = tif.asarray()
    if data.dtype.kind not in "uif":
        raise InputError(f"{path}: unsupported pixel type {data.dtype}")
    squeezed = np.squeeze(data)
    if ndim == 3 and squeezed.ndim == 2:
        raise InputError(f"{path}: holds one frame; a sequence needs at least 2 frames (T, Y, X)")
    if squeezed.ndim != ndim:
        want = "(T, Y, X)" if ndim == 3 else "(Y, X)"
        raise InputError(f"{path}: expected a {want} image, got shape {data.shape}")
    if not np.all(np.isfinite(squeezed)):
        raise InputError(f"{path}: contains NaN or infinite pixels")
    return squeezed.astype(np.float32, copy=False)


def load_sequence(info: SequenceInfo) -> SequenceData:
    """Load and cross-check the images of one sequence, in either layout.

    Raises
    ------
    InputError
        A file is missing or unreadable, the shapes or frame counts of the
        channels disagree, a multi-channel file does not hold the channels of
        ``[channels]``, or its metadata disagrees with the TOML files (or
        gives an implausible value).
    """
    if stacks.has_stack(info.path):
        return _load_stack_sequence(info)
    actin = read_tiff(info.path / ACTIN, 3)
    beads = read_tiff(info.path / BEADS, 3)
    rest = read_tiff(info.path / REST, 2)
    blank_path = info.path / BLANK
    blank = read_tiff(blank_path, 2) if blank_path.exists() else None
    if actin.shape != beads.shape:
        raise InputError(
            f"{info.path}: {ACTIN} {actin.shape} and {BEADS} {beads.shape} must have the same frames and size"
        )
    if rest.shape != beads.shape[1:]:
        raise InputError(f"{info.path / REST}: size {rest.shape} differs from the frames of {BEADS} {beads.shape[1:]}")
    if blank is not None and blank.shape != actin.shape[1:]:
        raise InputError(f"{blank_path}: size {blank.shape} differs from the frames of {ACTIN} {actin.shape[1:]}")
    return SequenceData(
        actin, beads, rest, blank, info.acquisition, {k: str(where) for k, (_, where) in info.declared.items()}
    )


def _load_stack_sequence(info: SequenceInfo) -> SequenceData:
    mixed = [name for name in (ACTIN, BEADS, REST, BLANK) if (info.path / name).exists()]
    if mixed:
        raise InputError(f"{info.path}: holds a stack file and separate TIFFs ({', '.join(mixed)}); keep one layout")
    if info.channels is None:
        raise InputError(
            f"{info.path}: a multi-channel sequence needs a [channels] table in "
            f"{info.path.parent.parent / EXPERIMENT_FILE} (actin = ..., beads = ..., index or name)"
            f"{stacks.describe_channels(info.path)}"
        )
    images = stacks.read_stack_sequence(info.path, info.channels)
    values = {k: v for k, (v, _) in info.declared.items()}
    sources = {k: str(where) for k, (_, where) in info.declared.items()}
    for key in FILE_METADATA_KEYS:
        values[key], sources[key] = stacks.reconcile(
            key, info.declared.get(key), images.metadata[key], images.stack_path, images.reader
        )
    # the TOML values were checked when the experiment was loaded
    warnings = (check_plausible(k, values[k], sources[k]) for k in FILE_METADATA_KEYS if k not in info.declared)
    return SequenceData(
        images.actin,
        images.beads,
        images.rest,
        images.blank,
        Acquisition(**values),
        sources,
        tuple(w for w in warnings if w),
    )


def check_experiment(path: str | os.PathLike, base: Settings) -> tuple[Experiment | None, list[str], list[str]]:
    """Validate every input of an experiment without analysing it.

    Parameters
    ----------
    path : path
        The experiment folder.
    base : Settings
        The settings the experiment's ``[settings]`` tables go over.

    Returns
    -------
    experiment : Experiment or None
        The sequences that passed the folder checks (None when
        ``experiment.toml`` itself is unusable).
    problems : list of str
        Every problem found (folders, metadata, settings, files, shapes,
        channels, image metadata that disagrees with the TOML files).
    warnings : list of str
        Values (of the TOML files or the images' metadata) outside their
        plausible range.
    """
    problems: list[str] = []
    try:
        experiment = load_experiment(path, problems=problems)
    except InputError as exc:
        return None, [str(exc)], []
    try:
        experiment.settings(base)
    except InputError as exc:
        problems.append(str(exc))
    warnings = {w for info in experiment.sequences for w in info.warnings}
    for info in experiment.sequences:
        try:
            warnings.update(load_sequence(info).warnings)
        except InputError as exc:
            problems.append(str(exc))
    return experiment, problems, sorted(warnings)


# --- atomic outputs -----------------------------------------------------------


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; move it onto ``path`` on success.

    An exception (or an interrupted run) leaves any previous ``path`` intact.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    # Not tempfile.mkstemp: it makes the file 0600 whatever the umask, and the
    # results should be as readable as any file the user writes.
    tmp_path = target.parent / f".{target.name}.{secrets.token_hex(6)}{target.suffix}.tmp"
    os.close(os.open(tmp_path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    finally:
        tmp_path.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a new empty folder beside ``path``; on success it replaces ``path`` whole.

    An exception (or an interrupted run) leaves any previous ``path`` as it
    was and removes the new folder. Leftovers of a killed process (hidden
    ``.<name>.*.tmp`` / ``.old`` siblings) are removed the next time.
    The old folder is first renamed aside: between the two renames ``path``
    is absent (a re-run then redoes it), never half-written.
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    for stale in target.parent.glob(f".{target.name}.*.tmp"):
        shutil.rmtree(stale, ignore_errors=True)
    for stale in target.parent.glob(f".{target.name}.*.old"):
        shutil.rmtree(stale, ignore_errors=True)
    # not tempfile.mkdtemp (0700 whatever the umask), as for atomic_path
    tmp = target.parent / f".{target.name}.{secrets.token_hex(6)}.tmp"
    tmp.mkdir()
    try:
        yield tmp
        old = target.with_name(f".{target.name}.{secrets.token_hex(6)}.old")
        if target.exists():
            os.replace(target, old)
        os.replace(tmp, target)
        shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_csv(frame, path: str | os.PathLike) -> None:
    """Write a pandas DataFrame as CSV, atomically."""
    with atomic_path(path) as tmp:
        frame.to_csv(tmp, index=False)


def write_json(obj: Any, path: str | os.PathLike) -> None:
    """Write JSON, atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n")


def save_figure(fig, path: str | os.PathLike, dpi: int = 120) -> None:
    """Save a matplotlib figure (format from the suffix), atomically."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")
