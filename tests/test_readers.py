"""Readers of image files: axes read from the file and mapped to (T, C, Y, X), metadata in um and s."""

import datetime
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import tifffile

from pipeline.errors import InputError
from pipeline.io import readers
from pipeline.io.readers import read_image, read_tiff_image

RNG = np.random.default_rng(1)
TCYX = RNG.integers(0, 4000, (3, 2, 12, 16), dtype=np.uint16)


def write_ome(path, data, **meta):
    tifffile.imwrite(path, data, photometric="minisblack", metadata=meta)
    return path


def test_ome_tiff_axes_channel_names_pixel_size_and_interval(tmp_path):
    path = write_ome(
        tmp_path / "s.ome.tif",
        TCYX,
        axes="TCYX",
        PhysicalSizeX=160.0,
        PhysicalSizeXUnit="nm",
        PhysicalSizeY=160.0,
        PhysicalSizeYUnit="nm",
        TimeIncrement=5000.0,
        TimeIncrementUnit="ms",
        Channel={"Name": ["FITC", "DAPI"]},
    )
    image = read_image(path)
    assert np.array_equal(image.data, TCYX) and image.data.dtype == np.uint16
    assert image.channel_names == ("FITC", "DAPI")
    assert image.pixel_size_um == pytest.approx(0.16, rel=1e-12)  # 160 nm, converted exactly up to rounding
    assert image.frame_interval_s == pytest.approx(5.0, rel=1e-12)  # 5000 ms


def test_ome_axes_in_another_order_are_transposed_not_reshaped(tmp_path):
    ctyx = np.ascontiguousarray(TCYX.transpose(1, 0, 2, 3))
    path = write_ome(tmp_path / "s.ome.tif", ctyx, axes="CTYX")
    assert np.array_equal(read_image(path).data, TCYX)


def test_ome_plane_time_stamps_are_read(tmp_path):
    stamps = [0.0, 5.1, 9.9]
    path = write_ome(tmp_path / "s.ome.tif", TCYX[:, 0], axes="TYX", Plane={"DeltaT": stamps})
    image = read_image(path)
    assert image.data.shape == (3, 1, 12, 16) and image.frame_interval_s is None
    assert np.array_equal(image.times_s, stamps)


def test_imagej_hyperstack_calibration_is_read(tmp_path):
    path = tmp_path / "s.tif"
    tifffile.imwrite(
        path,
        TCYX,
        imagej=True,
        resolution=(1 / 0.16, 1 / 0.16),
        metadata={"axes": "TCYX", "unit": "micron", "finterval": 5.0},
    )
    image = read_image(path)
    assert np.array_equal(image.data, TCYX)
    assert image.pixel_size_um == pytest.approx(0.16, rel=1e-6)  # resolution is stored as a rational
    assert image.frame_interval_s == 5.0 and image.channel_names is None


def test_uncalibrated_imagej_stack_has_no_pixel_size(tmp_path):
    path = tmp_path / "s.tif"
    tifffile.imwrite(path, TCYX, imagej=True, metadata={"axes": "TCYX"})
    image = read_image(path)
    assert image.pixel_size_um is None and image.frame_interval_s is None


def test_a_single_z_plane_is_accepted_and_a_z_stack_refused(tmp_path):
    one = write_ome(tmp_path / "one.ome.tif", TCYX[:, :, None], axes="TCZYX")
    assert np.array_equal(read_image(one).data, TCYX)
    many = write_ome(tmp_path / "z.ome.tif", np.stack([TCYX] * 3, axis=2), axes="TCZYX")
    with pytest.raises(InputError, match=r"z\.ome\.tif: a Z stack \(3 planes\)") as err:
        read_image(many)
    assert "Image > Properties" not in str(err.value)  # it has a T axis: a real Z stack


def test_a_time_series_labelled_z_says_how_to_relabel_it(tmp_path):
    path = tmp_path / "stack.tif"
    tifffile.imwrite(path, TCYX, imagej=True, metadata={"axes": "ZCYX"})  # Fiji: 3 slices, 1 frame
    with pytest.raises(
        InputError,
        match=r"stack\.tif: a Z stack \(3 planes\).*set them as frames with "
        r"Image > Properties",
    ):
        read_image(path)


def test_axes_the_file_does_not_name_are_refused_not_guessed(tmp_path):
    path = tmp_path / "s.tif"
    tifffile.imwrite(path, TCYX, photometric="minisblack")  # tifffile's shaped TIFF: axes 'QQYX'
    with pytest.raises(InputError, match="axes 'QQYX' .* cannot be mapped to T, C, Y, X.*OME-TIFF"):
        read_image(path)


def test_rgb_samples_are_refused(tmp_path):
    path = tmp_path / "rgb.tif"
    tifffile.imwrite(
        path, RNG.integers(0, 255, (2, 12, 16, 3), dtype=np.uint8), photometric="rgb", metadata={"axes": "TYXS"}
    )
    with pytest.raises(InputError, match="S = 3"):
        read_image(path)


def test_ome_tiff_of_several_positions_is_refused(tmp_path):
    path = tmp_path / "s.ome.tif"
    with tifffile.TiffWriter(path, ome=True) as tif:
        for position in range(2):
            tif.write(TCYX, photometric="minisblack", metadata={"axes": "TCYX"})
    with pytest.raises(InputError, match=r"holds 2 images \(positions\); a sequence is one position"):
        read_image(path)


def test_non_square_pixels_are_refused(tmp_path):
    path = write_ome(tmp_path / "s.ome.tif", TCYX, axes="TCYX", PhysicalSizeX=0.16, PhysicalSizeY=0.2)
    with pytest.raises(InputError, match="not square"):
        read_image(path)


@pytest.mark.parametrize("keep", [0.4, 0.8])
def test_truncated_ome_stack_is_reported(tmp_path, caplog, keep):
    path = write_ome(tmp_path / "s.ome.tif", TCYX, axes="TCYX")
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(InputError, match="unreadable or truncated TIFF") as err:
        read_image(path)
    assert str(err.value).startswith(f"{path}: ") and "\n" not in str(err.value)
    # tifffile's own error lines (it logs what it could not read) are in the message, not on the console too
    assert not [r for r in caplog.records if r.name == "tifffile"]


@pytest.mark.parametrize("compression", ["lzw", "zlib", "zstd"])
def test_compressed_tiffs_are_read(tmp_path, compression):
    # LZW (Micro-Manager, Fiji) and zstd need imagecodecs, a dependency
    path = tmp_path / "s.ome.tif"
    tifffile.imwrite(path, TCYX, photometric="minisblack", compression=compression, metadata={"axes": "TCYX"})
    assert np.array_equal(read_tiff_image(path).data, TCYX)


def test_vendor_format_without_bioio_names_the_extra(tmp_path, monkeypatch):
    path = tmp_path / "stack.nd2"
    path.write_bytes(b"\0" * 64)
    monkeypatch.setitem(sys.modules, "bioio", None)  # as if the extra were not installed
    with pytest.raises(InputError, match=r"stack\.nd2: .*bioio.*pipeline\[formats\]"):
        read_image(path)


def write_czi(path, data, names, pixel_size_um):
    pyczi = pytest.importorskip(
        "pylibCZIrw.czi", reason="the optional extra is not installed (pip install -e '.[formats]'): no CZI writer"
    )
    with pyczi.create_czi(str(path), exist_ok=True) as czi:
        for t in range(data.shape[0]):
            for c in range(data.shape[1]):
                czi.write(data[t, c], plane={"T": t, "C": c, "Z": 0})
        # libCZI's scale is in metres, whatever its docstring says (bioio reads it back in um)
        czi.write_metadata(
            "test", channel_names=dict(enumerate(names)), scale_x=pixel_size_um * 1e-6, scale_y=pixel_size_um * 1e-6
        )
    return path


def test_czi_is_read_through_bioio(tmp_path):
    pytest.importorskip("bioio_czi", reason="the optional extra is not installed (pip install -e '.[formats]')")
    path = write_czi(tmp_path / "stack.czi", TCYX, ("FITC", "DAPI"), 0.16)
    image = read_image(path)
    assert np.array_equal(image.data, TCYX)
    assert image.channel_names == ("FITC", "DAPI")
    assert image.pixel_size_um == pytest.approx(0.16, rel=1e-9)


def test_damaged_czi_is_reported(tmp_path):
    pytest.importorskip("bioio_czi", reason="the optional extra is not installed (pip install -e '.[formats]')")
    path = write_czi(tmp_path / "stack.czi", TCYX, ("FITC", "DAPI"), 0.16)
    path.write_bytes(path.read_bytes()[:2000])
    with pytest.raises(InputError, match=r"stack\.czi: "):
        read_image(path)


@pytest.mark.parametrize(
    "direct, standard, expected",
    [
        (datetime.timedelta(seconds=5), None, 5.0),  # bioio-nd2, bioio-czi (aicspylibczi)
        (None, datetime.timedelta(milliseconds=2500), 2.5),  # bioio-lif: only its reader's timelapse_interval
        (None, None, None),
        (7.0, None, None),  # a bare number: its unit is not known
    ],
)
def test_bioio_time_interval_from_either_place_the_plugins_put_it(caplog, direct, standard, expected):
    image = SimpleNamespace(time_interval=direct, reader=SimpleNamespace(timelapse_interval=standard))
    interval = readers._bioio_interval(image, Path("stack.lif"))
    assert (None if interval is None else interval.total_seconds()) == expected
    assert ("unknown unit" in caplog.text) == (direct == 7.0)
