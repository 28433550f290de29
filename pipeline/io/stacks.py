"""Multi-channel sequences: one stack file, its rest image and blank, their channels and metadata.

Layout of such a sequence folder (any format :mod:`pipeline.io.readers` reads)::

    stack.<ext>   (T, C, Y, X), a Z of size 1 allowed; or (T, Y, X) with the
                  channels interleaved in time ([channels] interleaved = n)
    rest.<ext>    the bead channel after trypsin: (C, Y, X), or (Y, X) alone
    blank.<ext>   optional: the actin channel without the cell, same rule

The pixel size and the frame interval come from the TOML files, from the
stack's metadata, or from both when they agree to :data:`AGREEMENT`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

from ..config import Channels
from ..errors import InputError
from .readers import ImageFile, read_image

STACK, REST, BLANK = "stack", "rest", "blank"
#: A value given in the TOML and in the file's metadata may differ by this much (relative).
AGREEMENT = 0.01
_LABELS = {"pixel_size_um": ("pixel size", "um"), "frame_interval_s": ("frame interval", "s")}


@dataclass(frozen=True)
class StackFiles:
    """The files of a multi-channel sequence folder."""

    stack: Path
    rest: Path
    blank: Path | None


@dataclass(frozen=True)
class StackImages:
    """The channels of a multi-channel sequence as float32 arrays, and the stack's metadata."""

    actin: np.ndarray
    beads: np.ndarray
    rest: np.ndarray
    blank: np.ndarray | None
    #: ``pixel_size_um`` and ``frame_interval_s`` (one channel's frames) from the
    #: stack's metadata, None where it has none.
    metadata: Mapping[str, float | None]
    stack_path: Path
    #: What read the stack (:attr:`ImageFile.reader`).
    reader: str = ""


def _role_files(folder: Path, stem: str) -> list[Path]:
    return sorted(
        p
        for p in folder.iterdir()
        if p.is_file() and not p.name.startswith(".") and p.name.split(".", 1)[0] == stem and "." in p.name
    )


def has_stack(folder: Path) -> bool:
    """Whether a sequence folder is in the multi-channel layout (holds a ``stack.<ext>``)."""
    return bool(_role_files(folder, STACK))


def find_stack_files(folder: Path) -> StackFiles:
    """The stack, rest and blank files of a sequence folder (one each at most).

    Raises
    ------
    InputError
        No stack or no rest image, or several files for one role.
    """
    found = {}
    for stem in (STACK, REST, BLANK):
        files = _role_files(folder, stem)
        if len(files) > 1:
            raise InputError(f"{folder}: several {stem} files ({', '.join(p.name for p in files)}); keep one")
        found[stem] = files[0] if files else None
    if found[STACK] is None:
        raise InputError(f"{folder}: no {STACK}.<ext> file")
    if found[REST] is None:
        raise InputError(f"{folder}: no {REST}.<ext> file (the bead channel after trypsin) beside {found[STACK].name}")
    return StackFiles(found[STACK], found[REST], found[BLANK])


def describe_channels(folder: Path) -> str:
    """``"; stack.ome.tif has channels 'FITC', 'DAPI'"`` (or how many), for a message; "" if unreadable."""
    try:
        image = read_image(find_stack_files(folder).stack)
    except InputError:  # the message this adds to is about something else
        return ""
    if image.channel_names:
        return f"; {image.path.name} has channels {', '.join(repr(name) for name in image.channel_names)}"
    return f"; {image.path.name} has {image.data.shape[1]} unnamed channels (give their indices 0, 1, ...)"


def channel_index(spec: int | str, image: ImageFile, names: tuple[str, ...] | None, n: int, role: str) -> int:
    """The index of channel ``spec`` (an index or a name) among the ``n`` channels of ``image``."""
    if isinstance(spec, int):
        if not 0 <= spec < n:
            raise InputError(f"{image.path}: has {n} channel(s); [channels] {role} = {spec} is not one of 0..{n - 1}")
        return spec
    if names is None:
        raise InputError(
            f"{image.path}: its metadata names no channels; give [channels] {role} as an index (0..{n - 1})"
        )
    if spec not in names:
        listed = ", ".join(f"'{name}'" for name in names)
        raise InputError(f"{image.path}: no channel named '{spec}' ([channels] {role}); its channels are: {listed}")
    return names.index(spec)


def _channels_of(image: ImageFile, interleaved: int) -> tuple[np.ndarray, tuple[str, ...] | None]:
    """(T, C, Y, X) pixels and channel names, the interleaved planes dealt into channels."""
    data = image.data
    if interleaved == 1:
        return data, image.channel_names
    t, c, y, x = data.shape
    if c != 1:
        raise InputError(
            f"{image.path}: has a C axis of {c} channels, but [channels] interleaved = {interleaved} "
            "says the channels alternate along T"
        )
    if t % interleaved:
        raise InputError(
            f"{image.path}: {t} planes are not a whole number of {interleaved}-channel cycles ([channels] interleaved)"
        )
    return data.reshape(t // interleaved, interleaved, y, x), None


def _pixels(data: np.ndarray, path: Path) -> np.ndarray:
    if data.dtype.kind not in "uif":
        raise InputError(f"{path}: unsupported pixel type {data.dtype}")
    if not np.all(np.isfinite(data)):
        raise InputError(f"{path}: contains NaN or infinite pixels")
    return data.astype(np.float32, copy=False)


def _one_plane(
    path: Path, spec: int | str, role: str, channels: Channels, stack: ImageFile, shape_yx: tuple[int, int]
) -> np.ndarray:
    """The ``role`` channel of a rest or blank file: (C, Y, X), or (Y, X) holding that channel alone."""
    image = read_image(path)
    a, b = image.pixel_size_um, stack.pixel_size_um
    if a is not None and b is not None and abs(a - b) > AGREEMENT * max(a, b):
        raise InputError(
            f"{path}: pixel size {a:.6g} um in its metadata differs from that of {stack.path} "
            f"({b:.6g} um): not the same camera and objective"
        )
    t, c = image.data.shape[:2]
    if t * c == 1:
        plane = image.data[0, 0]
    else:
        if channels.interleaved > 1 and c == 1 and t == channels.interleaved:
            data, names = _channels_of(image, channels.interleaved)  # one cycle of the interleaved loop
        else:
            data, names = image.data, image.channel_names
        if data.shape[0] != 1:
            raise InputError(f"{path}: holds {data.shape[0]} time points; expected one plane (C, Y, X or Y, X)")
        plane = data[0, channel_index(spec, image, names, data.shape[1], role)]
    if plane.shape != shape_yx:
        raise InputError(f"{path}: size {plane.shape} differs from the frames of the stack {shape_yx}")
    return _pixels(plane, path)


def stack_metadata(image: ImageFile, interleaved: int) -> dict[str, float | None]:
    """Pixel size (um) and frame interval of one channel (s) from a stack's metadata.

    Time stamps, when the file has them, win over the nominal interval: the
    interval is the median step between planes of the first channel.
    """
    interval = None
    times = image.times_s
    if times is not None and len(times) >= 2 * interleaved:
        interval = float(np.median(np.diff(times[::interleaved])))
    elif image.frame_interval_s is not None:
        interval = image.frame_interval_s * interleaved
    return {"pixel_size_um": image.pixel_size_um, "frame_interval_s": interval if interval and interval > 0 else None}


def read_stack_sequence(folder: Path, channels: Channels) -> StackImages:
    """Read and cross-check the files of a multi-channel sequence folder.

    Raises
    ------
    InputError
        A missing, unreadable or truncated file; axes that do not map to
        (T, C, Y, X); a channel that is not in the file; fewer than 2 frames;
        sizes that disagree.
    """
    files = find_stack_files(folder)
    image = read_image(files.stack)
    data, names = _channels_of(image, channels.interleaved)
    n_frames, n_channels = data.shape[:2]
    if n_channels < 2:
        raise InputError(
            f"{files.stack}: holds one channel; the actin and the bead channels are both needed "
            "(if they alternate in time, say so: [channels] interleaved = 2)"
        )
    if n_frames < 2:
        raise InputError(f"{files.stack}: holds one frame; a sequence needs at least 2 frames")
    ia = channel_index(channels.actin, image, names, n_channels, "actin")
    ib = channel_index(channels.beads, image, names, n_channels, "beads")
    if ia == ib:
        raise InputError(f"{files.stack}: [channels] actin and beads are the same channel ({ia})")
    shape_yx = data.shape[2:]
    rest = _one_plane(files.rest, channels.beads, "beads", channels, image, shape_yx)
    blank = None if files.blank is None else _one_plane(files.blank, channels.actin, "actin", channels, image, shape_yx)
    return StackImages(
        _pixels(data[:, ia], files.stack),
        _pixels(data[:, ib], files.stack),
        rest,
        blank,
        stack_metadata(image, channels.interleaved),
        files.stack,
        image.reader,
    )


def reconcile(
    key: str, declared: tuple[float, Path] | None, from_file: float | None, path: Path, reader: str = ""
) -> tuple[float, str]:
    """The value of one acquisition key and its source, from the TOML and the file's metadata.

    The source names the file the value came from (and ``reader``, what read
    the image's metadata, when that was used).

    Raises
    ------
    InputError
        The two disagree by more than :data:`AGREEMENT`, or neither gives it.
    """
    label, unit = _LABELS[key]
    read_by = f" (read by {reader})" if reader else ""
    if declared is None:
        if from_file is None:
            raise InputError(f"{path}: no {label} in its metadata; give {key} in experiment.toml")
        return from_file, f"metadata of {path}{read_by}"
    value, where = declared
    if from_file is None:
        return value, str(where)
    if abs(value - from_file) > AGREEMENT * max(value, from_file):
        raise InputError(
            f"{path}: {label} {from_file:.6g} {unit} in its metadata disagrees with "
            f"{key} = {value:.6g} in {where} (by more than {AGREEMENT:.0%})"
        )
    return value, f"{where} (agrees with the metadata of {path}{read_by})"
