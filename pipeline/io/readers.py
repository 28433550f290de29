"""Readers of microscope image files, behind one interface.

:func:`read_image` opens one file with the reader registered for its name and
returns an :class:`ImageFile`: the pixels with their axes mapped to
(T, C, Y, X) and what the file's metadata says about the pixel size, the frame
interval and the channel names. Axes are read from the file (tifffile's
series axes, bioio's dimensions), never guessed from the shape.

Registry (:data:`READERS`, by the end of the file name):

``.ome.tif``, ``.ome.tiff``, ``.tif``, ``.tiff``
    tifffile: OME-TIFF (OME-XML metadata), ImageJ hyperstacks (ImageJ
    description and resolution tags), and tifffile's own TIFFs that name
    their axes.
anything else (``.nd2``, ``.czi``, ``.lif``, ...)
    bioio with its plugins, the optional extra ``pipeline[formats]``.

Every problem is an :class:`~pipeline.errors.InputError` naming the file.
"""

from __future__ import annotations

import contextlib
import datetime
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np
import tifffile

from ..errors import InputError

log = logging.getLogger(__name__)

#: Axes every reader returns, in this order.
AXES = "TCYX"
#: Extra to install for the formats read through bioio.
FORMATS_EXTRA = "pip install 'pipeline[formats]'"
_LENGTH_UM = {
    "m": 1e6,
    "cm": 1e4,
    "mm": 1e3,
    "µm": 1.0,
    "μm": 1.0,
    "um": 1.0,
    "micron": 1.0,
    "microns": 1.0,
    "nm": 1e-3,
    "Å": 1e-4,
    "pm": 1e-6,
}
_TIME_S = {
    "s": 1.0,
    "sec": 1.0,
    "second": 1.0,
    "seconds": 1.0,
    "ms": 1e-3,
    "msec": 1e-3,
    "µs": 1e-6,
    "μs": 1e-6,
    "us": 1e-6,
    "min": 60.0,
    "h": 3600.0,
    "hour": 3600.0,
}
#: Two pixel sides (X, Y) further apart than this (relative) are not square pixels.
SQUARE_TOLERANCE = 0.01


@dataclass(frozen=True)
class ImageFile:
    """The pixels and metadata of one image file.

    Attributes
    ----------
    path : Path
        The file.
    data : ndarray
        Pixels indexed (t, c, y, x), in the file's own type; T and C are 1
        when the file has no such axis.
    channel_names : tuple of str, or None
        Names of the C axis as the metadata spells them (None: not named).
    pixel_size_um : float or None
        Side of a pixel in the sample plane from the metadata (um).
    frame_interval_s : float or None
        Nominal time between consecutive T indices from the metadata (s).
    times_s : ndarray or None
        Time stamp of each T index (first channel) from the metadata (s).
    reader : str
        The library (and plugin) that read it, with its version, e.g.
        ``"tifffile 2025.1.10"``: recorded with the values taken from the
        metadata.
    """

    path: Path
    data: np.ndarray
    channel_names: tuple[str, ...] | None = None
    pixel_size_um: float | None = None
    frame_interval_s: float | None = None
    times_s: np.ndarray | None = None
    reader: str = ""


def to_tcyx(data: np.ndarray, axes: str, path: Path) -> np.ndarray:
    """Map an array whose axes are named to (T, C, Y, X).

    Axes of size 1 that are not T, C, Y, X (a single Z plane, one sample per
    pixel) are dropped, missing T or C become size 1.

    Raises
    ------
    InputError
        A Z stack, or an axis that has no place in (T, C, Y, X).
    """
    axes = axes.upper()
    sizes = dict(zip(axes, data.shape))
    unmappable = f"{path}: axes '{axes}' (shape {'x'.join(map(str, data.shape))}) cannot be mapped to T, C, Y, X"
    # tifffile's codes for axes a file does not name (Q: unknown, I: ImageJ images of a plain stack)
    hint = (
        " (the file does not name its axes: save it as OME-TIFF or as an ImageJ hyperstack)"
        if set(axes) & set("QI")
        else ""
    )
    if len(axes) != data.ndim or len(sizes) != len(axes) or "Y" not in sizes or "X" not in sizes:
        raise InputError(unmappable + hint)
    if sizes.get("Z", 1) > 1:
        # a common slip in Fiji: a time series whose planes are labelled slices (Z) instead of frames (T)
        swapped = (
            " (if these planes are time points, the file calls them Z slices: in Fiji set them as frames "
            "with Image > Properties and save again)"
            if sizes.get("T", 1) == 1
            else ""
        )
        raise InputError(
            f"{path}: a Z stack ({sizes['Z']} planes) where one plane per time point is expected; "
            f"project it or keep the focal plane first{swapped}"
        )
    extra = [f"{a} = {n}" for a, n in sizes.items() if a not in AXES and n > 1]
    if extra:
        raise InputError(f"{unmappable}: {', '.join(extra)}{hint}")
    data = data[tuple(slice(None) if a in AXES else 0 for a in axes)]
    kept = [a for a in axes if a in AXES]
    for a in "TC":
        if a not in kept:
            data, kept = data[np.newaxis], [a, *kept]
    return np.transpose(data, [kept.index(a) for a in AXES])


def _scaled(value: Any, unit: Any, table: dict[str, float], what: str, path: Path) -> float | None:
    """A positive metadata value converted by its unit, or None (absent, zero, or unknown unit)."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    if not math.isfinite(value) or value <= 0:
        return None
    factor = table.get(str(unit).strip())
    if factor is None:
        log.warning("%s: %s unit %r not understood; the value %g is ignored", path, what, unit, value)
        return None
    return value * factor


def _square(x: float | None, y: float | None, path: Path) -> float | None:
    if x is not None and y is not None and abs(x - y) > SQUARE_TOLERANCE * max(x, y):
        raise InputError(
            f"{path}: pixels are not square ({x:g} um in X, {y:g} um in Y); the analysis needs one pixel size"
        )
    return x if x is not None else y


def _as_list(value: Any) -> list:
    if value is None:
        return []
    return value if isinstance(value, list) else [value]


def _ome_metadata(xml: str, path: Path) -> dict[str, Any]:
    """Channel names, pixel size, frame interval and time stamps of an OME-XML's first image."""
    try:
        images = _as_list(tifffile.xml2dict(xml).get("OME", {}).get("Image"))
    except Exception as exc:  # malformed XML: the pixels may still be fine, the metadata is not
        log.warning("%s: OME-XML not readable (%s); its metadata is ignored", path, exc)
        return {}
    if not images:
        return {}
    pixels = images[0].get("Pixels", {})
    names = [c.get("Name") for c in _as_list(pixels.get("Channel")) if isinstance(c, dict)]
    size_x = _scaled(pixels.get("PhysicalSizeX"), pixels.get("PhysicalSizeXUnit", "µm"), _LENGTH_UM, "pixel size", path)
    size_y = _scaled(pixels.get("PhysicalSizeY"), pixels.get("PhysicalSizeYUnit", "µm"), _LENGTH_UM, "pixel size", path)
    interval = _scaled(
        pixels.get("TimeIncrement"), pixels.get("TimeIncrementUnit", "s"), _TIME_S, "time increment", path
    )
    stamps = {}
    for plane in _as_list(pixels.get("Plane")):
        if isinstance(plane, dict) and plane.get("TheC", 0) == 0 and plane.get("TheZ", 0) == 0 and "DeltaT" in plane:
            t = _scaled(plane["DeltaT"], plane.get("DeltaTUnit", "s"), _TIME_S, "time stamp", path)
            stamps[int(plane.get("TheT", 0))] = 0.0 if t is None else t
    n_t = int(pixels.get("SizeT", 1))
    times = np.array([stamps[t] for t in range(n_t)]) if n_t > 1 and set(stamps) >= set(range(n_t)) else None
    return {
        "channel_names": tuple(str(n) for n in names) if names and all(n is not None for n in names) else None,
        "pixel_size_um": _square(size_x, size_y, path),
        "frame_interval_s": interval,
        "times_s": times,
    }


def _imagej_metadata(meta: dict[str, Any], page: tifffile.TiffPage, path: Path) -> dict[str, Any]:
    """Pixel size (resolution tags in ImageJ's unit) and frame interval of an ImageJ TIFF."""
    unit = meta.get("unit")
    sizes = []
    for tag in ("XResolution", "YResolution"):
        res = page.tags.get(tag)
        num, den = res.value if res is not None else (0, 1)
        # the tag holds pixels per unit; ImageJ leaves it 1 and the unit unset when uncalibrated
        sizes.append(
            _scaled(den / num if num else None, unit, _LENGTH_UM, "pixel size", path)
            if unit not in (None, "", "pixel", "pixels")
            else None
        )
    interval = _scaled(meta.get("finterval"), meta.get("tunit", "sec"), _TIME_S, "frame interval", path)
    return {"pixel_size_um": _square(*sizes, path), "frame_interval_s": interval}


class _LogCollector(logging.Filter):
    """Keeps the errors tifffile logs (they go into the InputError, not to the console); passes the rest."""

    def __init__(self) -> None:
        super().__init__()
        self.messages: list[str] = []

    def filter(self, record: logging.LogRecord) -> bool:
        if record.levelno < logging.ERROR:
            return True
        self.messages.append(record.getMessage())
        return False


@contextlib.contextmanager
def open_tiff(path: Path) -> Iterator[tifffile.TiffFile]:
    """Open a TIFF for reading; a missing, damaged or truncated file raises InputError.

    tifffile reads what it can of a damaged file and only logs the rest (a
    page offset past the end, a series that does not reshape): those messages
    are collected so that a truncated stack is not taken for a short one.
    """
    if not path.exists():
        raise InputError(f"{path}: file not found")
    problems = _LogCollector()
    tiff_log = logging.getLogger("tifffile")
    tiff_log.addFilter(problems)
    try:
        with tifffile.TiffFile(path) as tif:
            size = tif.filehandle.size
            for page in tif.pages:
                ends = np.add(page.dataoffsets, page.databytecounts)
                if len(ends) and int(ends.max()) > size:
                    raise InputError(f"{path}: unreadable or truncated TIFF (image data end past the end of the file)")
            yield tif
    except InputError:
        raise
    except Exception as exc:  # tifffile raises many types for corrupt files
        raise InputError(f"{path}: unreadable or truncated TIFF ({exc})") from None
    finally:
        tiff_log.removeFilter(problems)
    if problems.messages:
        raise InputError(f"{path}: unreadable or truncated TIFF ({problems.messages[0]})")


def read_tiff_image(path: Path) -> ImageFile:
    """Read an OME-TIFF, an ImageJ hyperstack or a TIFF whose axes are named (tifffile)."""
    with open_tiff(path) as tif:
        if tif.is_ome and len(tif.series) > 1:
            raise InputError(
                f"{path}: holds {len(tif.series)} images (positions); a sequence is one position: "
                "save each position to its own sequence folder"
            )
        series = tif.series[0]
        data = series.asarray()
        axes = series.axes
        if tif.is_ome:
            meta = _ome_metadata(tif.ome_metadata, path)
        elif tif.is_imagej:
            meta = _imagej_metadata(tif.imagej_metadata or {}, tif.pages[0], path)
        else:
            meta = {}
    return ImageFile(path, to_tcyx(data, axes, path), **meta, reader=f"tifffile {tifffile.__version__}")


def _bioio_interval(image: Any, path: Path) -> datetime.timedelta | None:
    """The time between T indices of a bioio image, or None.

    Plugins differ: some give it as ``time_interval``, bioio-lif only as its
    reader's ``timelapse_interval``. (Not ``standard_metadata``: that parses
    the whole OME metadata, slowly and with tracebacks logged for fields
    unrelated to ours.)
    """
    interval = image.time_interval
    if interval is None:
        interval = getattr(image.reader, "timelapse_interval", None)
    if interval is not None and not isinstance(interval, datetime.timedelta):
        log.warning("%s: time interval %r of unknown unit in its metadata; it is ignored", path, interval)
        return None
    return interval


def _bioio_reader(image: Any) -> str:
    """bioio's version and that of the plugin that read ``image`` (e.g. ``"bioio 3.6.0, bioio-czi 3.0.1"``)."""
    from importlib import metadata

    found = []
    for module in ("bioio", type(image.reader).__module__.split(".")[0]):
        name = module.replace("_", "-")
        try:
            found.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            found.append(name)
    return ", ".join(dict.fromkeys(found))


def read_bioio_image(path: Path) -> ImageFile:
    """Read a vendor file (.nd2, .czi, .lif, ...) through bioio and its installed plugins."""
    if not path.exists():
        raise InputError(f"{path}: file not found")
    try:
        from bioio import BioImage
        from bioio_base.exceptions import UnsupportedFileFormatError
    except ImportError:
        raise InputError(
            f"{path}: '{path.suffix}' files are read through bioio, which is not installed; "
            f"install the optional extra: {FORMATS_EXTRA}"
        ) from None
    try:
        image = BioImage(path)
        if len(image.scenes) > 1:
            raise InputError(
                f"{path}: holds {len(image.scenes)} scenes (positions); a sequence is one position: "
                "export each position to its own sequence folder"
            )
        order = image.dims.order
        data = np.asarray(image.get_image_data(order))
        names = tuple(str(n) for n in image.channel_names) if image.channel_names else None
        sizes = image.physical_pixel_sizes  # um by bioio's convention
        interval = _bioio_interval(image, path)
        reader = _bioio_reader(image)
    except InputError:
        raise
    except UnsupportedFileFormatError:
        raise InputError(
            f"{path}: no installed bioio plugin reads '{path.suffix}' files "
            f"(the extra installs those for .nd2, .czi and .lif: {FORMATS_EXTRA})"
        ) from None
    except Exception as exc:  # each plugin raises its own types for damaged files
        raise InputError(f"{path}: unreadable or truncated file ({type(exc).__name__}: {exc})") from None
    size_x = _scaled(sizes.X, "µm", _LENGTH_UM, "pixel size", path)
    size_y = _scaled(sizes.Y, "µm", _LENGTH_UM, "pixel size", path)
    seconds = interval.total_seconds() if interval is not None else None
    return ImageFile(
        path,
        to_tcyx(data, order, path),
        names,
        _square(size_x, size_y, path),
        _scaled(seconds, "s", _TIME_S, "time interval", path),
        reader=reader,
    )


#: Reader of each file-name ending, longest ending first; other endings go to bioio.
READERS: dict[str, Callable[[Path], ImageFile]] = {
    ".ome.tiff": read_tiff_image,
    ".ome.tif": read_tiff_image,
    ".tiff": read_tiff_image,
    ".tif": read_tiff_image,
}


def read_image(path: str | Path) -> ImageFile:
    """Read one image file with the reader registered for its name (:data:`READERS`, else bioio)."""
    path = Path(path)
    name = path.name.lower()
    reader = next((r for end, r in READERS.items() if name.endswith(end)), read_bioio_image)
    return reader(path)
