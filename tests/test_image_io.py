"""Map images through Pillow (corridor.core.image_io): real map files and real files written to tmp_path.

Oracles that do not go through our reader: the bytes of binary PGM rasters (a P5 raster is the
pixels, row by row), arrays we generate and write, and pixel digests of the public PNG maps
recorded with the project's previous, independent numpy + zlib PNG decoder.
"""

from __future__ import annotations

import hashlib
import os
import re
import struct
import zlib
from pathlib import Path

import numpy as np
import pytest
from PIL import Image as PILImage

from corridor.core.errors import MapLoadError
from corridor.core.image_io import read_image, write_pgm, write_png

SHARED_MAPS = Path(
    os.environ.get("CORRIDOR_SHARED_MAPS") or Path(__file__).resolve().parents[2] / "shared" / "maps"
)
SHIPPED_MAPS = Path(__file__).resolve().parents[1] / "maps"
RNG = np.random.default_rng(20260101)


def _p5_raster(path: Path) -> np.ndarray:
    """The pixels of an 8-bit binary PGM straight from its bytes (the raster is its last bytes)."""
    data = path.read_bytes()
    fields = re.sub(rb"#[^\n]*", b" ", data[:512]).split()
    assert fields[0] == b"P5" and int(fields[3]) == 255, path
    cols, rows = int(fields[1]), int(fields[2])
    return np.frombuffer(data[len(data) - rows * cols :], dtype=np.uint8).reshape(rows, cols)


# ------------------------------------------------------------------------------------------------------
# Real map files
# ------------------------------------------------------------------------------------------------------


def _images(folder: Path, suffix: str) -> list[Path]:
    return sorted(folder.rglob(f"*{suffix}")) if folder.is_dir() else []


@pytest.mark.parametrize("path", _images(SHIPPED_MAPS, ".pgm"), ids=lambda p: p.name)
def test_shipped_map_pixels_are_the_pgm_raster(path: Path) -> None:
    image = read_image(path)
    assert image.maxval == 255 and image.channels == 1
    np.testing.assert_array_equal(image.pixels[:, :, 0], _p5_raster(path))
    assert set(np.unique(image.pixels).tolist()) >= {0, 254}  # obstacles and free floor


@pytest.mark.skipif(not _images(SHARED_MAPS, ".pgm"), reason="shared maps folder absent")
@pytest.mark.parametrize("path", _images(SHARED_MAPS, ".pgm"), ids=lambda p: str(p.relative_to(SHARED_MAPS)))
def test_shared_pgm_maps_pixels_are_the_raster(path: Path) -> None:
    image = read_image(path)
    np.testing.assert_array_equal(image.pixels[:, :, 0], _p5_raster(path))


#: (rows, cols, channels, sha256 of the pixel bytes) as decoded by the previous numpy + zlib decoder.
PNG_DIGESTS = {
    "aws_small_warehouse/005/map_rotated.png": (423, 286, 3, "18f30e3d73cd5995"),
    "isaac_warehouse/carter_warehouse_navigation.png": (776, 480, 4, "5ec7ee152f56cae6"),
    "isaac_warehouse/iw_hub_warehouse_navigation.png": (814, 560, 4, "b7e1b873ee1c492a"),
}


@pytest.mark.skipif(not SHARED_MAPS.is_dir(), reason="shared maps folder absent")
@pytest.mark.parametrize("name", sorted(PNG_DIGESTS))
def test_shared_png_maps_read_the_same_pixels_as_before(name: str) -> None:
    rows, cols, channels, digest = PNG_DIGESTS[name]
    image = read_image(SHARED_MAPS / name)
    assert image.pixels.shape == (rows, cols, channels) and image.pixels.dtype == np.uint8
    assert hashlib.sha256(image.pixels.tobytes()).hexdigest()[:16] == digest
    if name.startswith("isaac"):  # Isaac maps: black, white and grey 127 (unknown), all opaque
        colours = {tuple(c) for c in np.unique(image.pixels.reshape(-1, 4), axis=0).tolist()}
        assert colours == {(0, 0, 0, 255), (127, 127, 127, 255), (255, 255, 255, 255)}
        assert image.opacity() is not None and float(image.opacity().min()) == 1.0


# ------------------------------------------------------------------------------------------------------
# Every format and mode a map_server map may use
# ------------------------------------------------------------------------------------------------------


def _planes(rows: int = 23, cols: int = 41) -> np.ndarray:
    return RNG.integers(0, 256, size=(rows, cols, 4)).astype(np.uint8)


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
@pytest.mark.parametrize("fmt", ["png", "bmp", "tiff", "webp"])
def test_lossless_formats_read_back_exactly(fmt: str, channels: int, tmp_path: Path) -> None:
    if fmt == "bmp" and channels in (2, 4):
        pytest.skip("BMP as Pillow writes it: grey or RGB")
    if fmt == "webp" and channels < 3:
        pytest.skip("WebP stores colour only")
    planes = _planes()[:, :, :channels]
    array = planes[:, :, 0] if channels == 1 else planes
    path = tmp_path / f"m.{fmt}"
    PILImage.fromarray(array).save(path, **({"lossless": True, "exact": True} if fmt == "webp" else {}))
    image = read_image(path)
    assert image.maxval == 255 and image.channels == channels
    np.testing.assert_array_equal(image.pixels, planes)


def test_jpeg_is_read(tmp_path: Path) -> None:
    grey = np.full((16, 24), 200, dtype=np.uint8)
    grey[:, :8] = 0
    PILImage.fromarray(grey).save(tmp_path / "m.jpg", quality=95)
    image = read_image(tmp_path / "m.jpg")
    assert image.pixels.shape == (16, 24, 1)
    assert np.abs(image.pixels[:, :, 0].astype(int) - grey).max() <= 12  # lossy, but the same picture


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def test_adam7_interlaced_png(tmp_path: Path) -> None:
    """A 2 x 2 grey PNG, Adam7-interlaced by hand: pass 1 holds (0, 0), pass 6 (0, 1), pass 7 row 1
    (passes 2-5 are empty at this size); each reduced row has filter byte 0."""
    grey = np.array([[10, 200], [77, 255]], dtype=np.uint8)
    raw = bytes([0, grey[0, 0], 0, grey[0, 1], 0, grey[1, 0], grey[1, 1]])
    ihdr = struct.pack(">IIBBBBB", 2, 2, 8, 0, 0, 0, 1)  # width, height, depth 8, grey, interlace 1
    data = b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr) + _chunk(b"IDAT", zlib.compress(raw)) + _chunk(b"IEND", b"")
    (tmp_path / "i.png").write_bytes(data)
    np.testing.assert_array_equal(read_image(tmp_path / "i.png").pixels[:, :, 0], grey)


def test_sixteen_bit_grey_png_and_pgm(tmp_path: Path) -> None:
    wide = RNG.integers(0, 65536, size=(9, 13)).astype(np.uint16)
    for name in ("w.png", "w.pgm"):
        PILImage.fromarray(wide).save(tmp_path / name)
        image = read_image(tmp_path / name)
        assert image.maxval == 65535 and image.pixels.dtype == np.uint16, name
        np.testing.assert_array_equal(image.pixels[:, :, 0], wide)


def test_palette_png_with_and_without_transparency(tmp_path: Path) -> None:
    palette = np.array([[0, 0, 0], [255, 255, 255], [128, 64, 32], [10, 200, 90]], dtype=np.uint8)
    index = RNG.integers(0, 4, size=(11, 17)).astype(np.uint8)
    img = PILImage.fromarray(index).convert("P")
    img.putpalette(palette.ravel().tolist())
    img.save(tmp_path / "p.png")
    np.testing.assert_array_equal(read_image(tmp_path / "p.png").pixels, palette[index])
    img.save(tmp_path / "t.png", transparency=bytes([255, 128, 0, 255]))
    rgba = read_image(tmp_path / "t.png").pixels
    alpha = np.array([255, 128, 0, 255], dtype=np.uint8)
    np.testing.assert_array_equal(rgba, np.concatenate([palette, alpha[:, None]], axis=1)[index])


def test_grey_colour_key_adds_alpha(tmp_path: Path) -> None:
    grey = RNG.integers(0, 8, size=(7, 9)).astype(np.uint8)
    PILImage.fromarray(grey).save(tmp_path / "k.png", transparency=3)
    image = read_image(tmp_path / "k.png")
    assert image.channels == 2
    np.testing.assert_array_equal(image.pixels[:, :, 0], grey)
    np.testing.assert_array_equal(image.opacity(), np.where(grey == 3, 0.0, 1.0))
    rgb = RNG.integers(0, 3, size=(7, 9, 3)).astype(np.uint8)
    PILImage.fromarray(rgb).save(tmp_path / "c.png", transparency=(1, 2, 0))
    image = read_image(tmp_path / "c.png")
    assert image.channels == 4
    np.testing.assert_array_equal(image.pixels[:, :, :3], rgb)
    np.testing.assert_array_equal(image.opacity(), np.where(np.all(rgb == (1, 2, 0), axis=2), 0.0, 1.0))


def test_bilevel_images_are_black_and_white(tmp_path: Path) -> None:
    bits = RNG.integers(0, 2, size=(5, 11)).astype(bool)
    PILImage.fromarray(bits).save(tmp_path / "b.pbm")
    np.testing.assert_array_equal(read_image(tmp_path / "b.pbm").pixels[:, :, 0], np.where(bits, 255, 0))
    # plain PBM: 1 is black
    (tmp_path / "a.pbm").write_bytes(b"P1\n3 2\n1 0 1\n0 0 1\n")
    np.testing.assert_array_equal(read_image(tmp_path / "a.pbm").pixels[:, :, 0], [[0, 255, 0], [255, 255, 0]])


def test_pgm_headers_ascii_rasters_and_odd_maxval(tmp_path: Path) -> None:
    values = np.array([[0, 1023, 512], [7, 8, 9]], dtype=np.uint16)
    header = b"P5 # kind\n# a full line\n3 # width\n 2\n#max\n1023\n"
    (tmp_path / "m.pgm").write_bytes(header + values.astype(">u2").tobytes())
    np.testing.assert_allclose(read_image(tmp_path / "m.pgm").lightness(), values / 1023.0, atol=1.0 / 65535)
    tricky = np.array([[10, 32, 35]], dtype=np.uint8)  # raster bytes that look like whitespace and '#'
    (tmp_path / "t.pgm").write_bytes(b"P5\n3 1\n255\n" + tricky.tobytes())
    np.testing.assert_array_equal(read_image(tmp_path / "t.pgm").pixels[:, :, 0], tricky)
    (tmp_path / "a.pgm").write_bytes(b"P2\n# c\n2 2\n15\n0 15\n 3\n4\n")
    np.testing.assert_allclose(read_image(tmp_path / "a.pgm").lightness(), [[0, 1], [3 / 15, 4 / 15]])


def test_ppm_binary_and_ascii(tmp_path: Path) -> None:
    rgb = RNG.integers(0, 256, size=(3, 4, 3)).astype(np.uint8)
    (tmp_path / "c.ppm").write_bytes(b"P6\n4 3\n255\n" + rgb.tobytes())
    np.testing.assert_array_equal(read_image(tmp_path / "c.ppm").pixels, rgb)
    (tmp_path / "a.ppm").write_bytes(b"P3\n4 3\n255\n" + " ".join(str(v) for v in rgb.ravel()).encode())
    image = read_image(tmp_path / "a.ppm")
    np.testing.assert_array_equal(image.pixels, rgb)
    np.testing.assert_allclose(image.lightness(), rgb.mean(axis=2) / 255.0)


def test_writers_round_trip(tmp_path: Path) -> None:
    grey = RNG.integers(0, 256, size=(13, 29)).astype(np.uint8)
    path = write_pgm(tmp_path / "g.pgm", grey, comment="two\nlines")
    np.testing.assert_array_equal(_p5_raster(path), grey)
    np.testing.assert_array_equal(np.asarray(PILImage.open(path)), grey)  # Pillow reads what we write
    assert path.read_bytes().startswith(b"P5\n# two\n# lines\n29 13\n255\n")
    wide = RNG.integers(0, 65536, size=(5, 7)).astype(np.uint16)
    back = read_image(write_pgm(tmp_path / "w.pgm", wide))
    assert back.maxval == 65535
    np.testing.assert_array_equal(back.pixels[:, :, 0], wide)
    for planes in (grey, _planes()[:, :, :2], _planes()[:, :, :3], _planes()):
        image = read_image(write_png(tmp_path / "c.png", planes))
        np.testing.assert_array_equal(image.pixels, planes if planes.ndim == 3 else planes[:, :, None])


def test_writers_reject_bad_arrays(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="uint8 or uint16"):
        write_pgm(tmp_path / "x.pgm", np.zeros((2, 2), dtype=np.float32))
    with pytest.raises(ValueError, match="2-D"):
        write_pgm(tmp_path / "x.pgm", np.zeros((2, 2, 3), dtype=np.uint8))
    with pytest.raises(ValueError, match="shape"):
        write_png(tmp_path / "x.png", np.zeros((2, 2, 5), dtype=np.uint8))


# ------------------------------------------------------------------------------------------------------
# Errors name the field and the file
# ------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("name", "payload", "needle"),
    [
        ("t.pgm", b"P5\n4 4\n255\n" + bytes(10), "cannot decode"),
        ("h.pgm", b"P5\n4 4\n", "cannot decode"),
        ("g.pgm", b"GIF89a....", "unrecognised format"),
        ("z.pgm", b"", "unrecognised format"),
        ("x.png", b"\x89PNG\r\n\x1a\n" + bytes(30), "unrecognised format"),
        ("n.png", b"just some text, not an image", "unrecognised format"),
    ],
)
def test_bad_image_files(tmp_path: Path, name: str, payload: bytes, needle: str) -> None:
    path = tmp_path / name
    path.write_bytes(payload)
    with pytest.raises(MapLoadError) as info:
        read_image(path)
    assert info.value.field == "image" and info.value.value == str(path)
    assert needle in str(info.value).lower()


def test_truncated_real_png(tmp_path: Path) -> None:
    whole = write_png(tmp_path / "w.png", _planes(64, 64)).read_bytes()
    (tmp_path / "cut.png").write_bytes(whole[: len(whole) // 2])
    with pytest.raises(MapLoadError, match="cannot decode") as info:
        read_image(tmp_path / "cut.png")
    assert info.value.field == "image"


def test_missing_image_file_and_directory(tmp_path: Path) -> None:
    with pytest.raises(MapLoadError, match="not found") as info:
        read_image(tmp_path / "nope.png")
    assert info.value.field == "image"
    with pytest.raises(MapLoadError, match="directory"):
        read_image(tmp_path)
