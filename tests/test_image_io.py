"""PGM/PPM and PNG decoding and writing (corridor.core.image_io), on real files written to tmp_path."""

from __future__ import annotations

import os
import struct
import time
import zlib
from pathlib import Path

import numpy as np
import pytest

from corridor.core.errors import MapLoadError
from corridor.core.image_io import (
    decode_png,
    read_image,
    read_pgm,
    read_png,
    write_pgm,
    write_png,
)

SHARED_MAPS = Path(
    os.environ.get("CORRIDOR_SHARED_MAPS") or Path(__file__).resolve().parents[2] / "shared" / "maps"
)
RNG = np.random.default_rng(20260101)

# ------------------------------------------------------------------------------------------------------
# An independent PNG encoder for the tests: forward filters straight from the PNG specification.
# ------------------------------------------------------------------------------------------------------


def _chunk(ctype: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + ctype + body + struct.pack(">I", zlib.crc32(ctype + body))


def _paeth(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    a, b, c = a.astype(np.int32), b.astype(np.int32), c.astype(np.int32)
    p = a + b - c
    pa, pb, pc = np.abs(p - a), np.abs(p - b), np.abs(p - c)
    return np.where((pa <= pb) & (pa <= pc), a, np.where(pb <= pc, b, c))


def _filter_rows(lines: np.ndarray, bpp: int, filters: list[int]) -> bytes:
    """Apply PNG filter ``filters[r]`` to each row of unfiltered bytes ``lines`` (rows, stride)."""
    rows, stride = lines.shape
    x = lines.astype(np.int32)
    left = np.zeros_like(x)
    left[:, bpp:] = x[:, :-bpp]
    up = np.zeros_like(x)
    up[1:] = x[:-1]
    upleft = np.zeros_like(x)
    upleft[1:, bpp:] = x[:-1, :-bpp]
    predictors = {
        0: np.zeros_like(x),
        1: left,
        2: up,
        3: (left + up) // 2,
        4: _paeth(left, up, upleft),
    }
    out = np.zeros((rows, stride + 1), dtype=np.uint8)
    for r, f in enumerate(filters):
        out[r, 0] = f
        out[r, 1:] = ((x[r] - predictors[f][r]) % 256).astype(np.uint8)
    return out.tobytes()


def encode_png(
    samples: np.ndarray,
    ctype: int,
    depth: int = 8,
    filters: list[int] | None = None,
    palette: np.ndarray | None = None,
    trns: bytes | None = None,
    idat_parts: int = 1,
    interlace: int = 0,
) -> bytes:
    """PNG bytes for (rows, cols, channels) integer samples (already at ``depth``)."""
    rows, cols, channels = samples.shape
    if depth == 16:
        lines = samples.astype(">u2").reshape(rows, cols * channels).view(np.uint8).reshape(rows, -1)
    elif depth == 8:
        lines = samples.astype(np.uint8).reshape(rows, cols * channels)
    else:
        per_byte = 8 // depth
        padded = np.zeros((rows, -(-cols // per_byte) * per_byte), dtype=np.uint8)
        padded[:, :cols] = samples[:, :, 0]
        groups = padded.reshape(rows, -1, per_byte)
        shifts = np.arange(8 - depth, -1, -depth, dtype=np.uint8)
        lines = np.bitwise_or.reduce(groups << shifts, axis=2).astype(np.uint8)
    bpp = max(1, channels * depth // 8)
    filters = filters if filters is not None else [r % 5 for r in range(rows)]
    data = zlib.compress(_filter_rows(lines, bpp, filters))
    parts = np.array_split(np.frombuffer(data, dtype=np.uint8), idat_parts)
    ihdr = struct.pack(">IIBBBBB", cols, rows, depth, ctype, 0, 0, interlace)
    out = b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", ihdr)
    out += _chunk(b"tEXt", b"Comment\x00made by a test")
    if palette is not None:
        out += _chunk(b"PLTE", palette.astype(np.uint8).tobytes())
    if trns is not None:
        out += _chunk(b"tRNS", trns)
    for part in parts:
        out += _chunk(b"IDAT", part.tobytes())
    return out + _chunk(b"IEND", b"")


CHANNELS = {0: 1, 2: 3, 4: 2, 6: 4}


# ------------------------------------------------------------------------------------------------------
# PNG decoding
# ------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("ctype", [0, 2, 4, 6])
@pytest.mark.parametrize("depth", [8, 16])
@pytest.mark.parametrize("filt", [0, 1, 2, 3, 4, None])
def test_png_every_filter_colour_type_and_depth(ctype: int, depth: int, filt: int | None) -> None:
    channels = CHANNELS[ctype]
    samples = RNG.integers(0, 2**depth, size=(9, 13, channels))
    filters = None if filt is None else [filt] * 9
    image = decode_png(encode_png(samples, ctype, depth, filters=filters, idat_parts=3))
    assert image.maxval == 2**depth - 1
    assert image.pixels.dtype == (np.uint8 if depth == 8 else np.uint16)
    assert image.pixels.shape == (9, 13, channels)
    np.testing.assert_array_equal(image.pixels, samples)
    assert image.has_alpha == (ctype in (4, 6))


@pytest.mark.parametrize("depth", [1, 2, 4])
def test_png_sub_byte_grey_scaled_to_8_bit(depth: int) -> None:
    samples = RNG.integers(0, 2**depth, size=(7, 11, 1))  # 11 px: rows end with padding bits
    image = decode_png(encode_png(samples, 0, depth))
    assert image.maxval == 255
    np.testing.assert_array_equal(image.pixels[:, :, 0], samples[:, :, 0] * (255 // (2**depth - 1)))


@pytest.mark.parametrize("depth", [1, 2, 4, 8])
def test_png_palette_with_and_without_trns(depth: int, tmp_path: Path) -> None:
    n = 2**depth
    palette = RNG.integers(0, 256, size=(n, 3))
    index = RNG.integers(0, n, size=(6, 10, 1))
    image = decode_png(encode_png(index, 3, depth, palette=palette))
    np.testing.assert_array_equal(image.pixels, palette[index[:, :, 0]])
    assert not image.has_alpha
    alphas = RNG.integers(0, 256, size=max(1, n // 2))  # tRNS may be shorter than PLTE
    path = tmp_path / "p.png"
    path.write_bytes(encode_png(index, 3, depth, palette=palette, trns=alphas.astype(np.uint8).tobytes()))
    rgba = read_png(path)
    full_alpha = np.full(n, 255)
    full_alpha[: len(alphas)] = alphas
    np.testing.assert_array_equal(rgba[:, :, :3], palette[index[:, :, 0]])
    np.testing.assert_array_equal(rgba[:, :, 3], full_alpha[index[:, :, 0]])


def test_png_colour_key_trns_adds_alpha() -> None:
    grey = RNG.integers(0, 4, size=(5, 6, 1))
    image = decode_png(encode_png(grey, 0, 8, trns=struct.pack(">H", 2)))
    assert image.has_alpha
    np.testing.assert_array_equal(image.pixels[:, :, 1], np.where(grey[:, :, 0] == 2, 0, 255))
    rgb = RNG.integers(0, 2, size=(5, 6, 3))
    image = decode_png(encode_png(rgb, 2, 8, trns=struct.pack(">HHH", 1, 0, 1)))
    key = np.all(rgb == (1, 0, 1), axis=2)
    np.testing.assert_array_equal(image.pixels[:, :, 3], np.where(key, 0, 255))


def _bad(data: bytes, needle: str) -> None:
    with pytest.raises(MapLoadError) as info:
        decode_png(data, "x.png")
    assert info.value.field == "image"
    assert needle in str(info.value).lower()


def test_png_errors_name_the_problem() -> None:
    grey = RNG.integers(0, 256, size=(4, 4, 1))
    good = encode_png(grey, 0)
    _bad(encode_png(grey, 0, interlace=1), "interlace")
    _bad(good[: len(good) // 2], "truncated")
    corrupt = bytearray(good)
    idat = good.index(b"IDAT")
    corrupt[idat + 6] ^= 0xFF
    _bad(bytes(corrupt), "crc")
    (length,) = struct.unpack(">I", good[idat - 4 : idat])
    raw = bytearray(zlib.decompress(good[idat + 4 : idat + 4 + length]))
    raw[0] = 7  # filter type 7 does not exist
    body = zlib.compress(bytes(raw))
    ihdr_end = good.index(b"tEXt") - 4
    _bad(good[:ihdr_end] + _chunk(b"IDAT", body) + _chunk(b"IEND", b""), "filter type")
    _bad(good[:ihdr_end] + _chunk(b"IEND", b""), "no idat")
    _bad(good[:ihdr_end] + _chunk(b"IDAT", b"not zlib at all") + _chunk(b"IEND", b""), "corrupt")
    _bad(encode_png(RNG.integers(0, 4, size=(3, 3, 1)), 3, 8), "plte")
    _bad(encode_png(np.full((3, 3, 1), 5), 3, 8, palette=np.zeros((4, 3))), "palette index")
    _bad(encode_png(RNG.integers(0, 2, size=(3, 3, 3)), 2, 4), "bit depth")
    header = b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", 0, 5, 8, 0, 0, 0, 0))
    _bad(header + _chunk(b"IEND", b""), "empty")
    _bad(good[:ihdr_end] + _chunk(b"ABCD", b"") + good[ihdr_end:], "critical")


def test_png_writer_round_trip_and_read_png_shapes(tmp_path: Path) -> None:
    for channels in (1, 2, 3, 4):
        arr = RNG.integers(0, 256, size=(17, 23, channels)).astype(np.uint8)
        path = write_png(tmp_path / f"c{channels}.png", arr[:, :, 0] if channels == 1 else arr)
        back = read_png(path)
        np.testing.assert_array_equal(back, arr[:, :, 0] if channels == 1 else arr)
        assert read_image(path).channels == channels


def test_large_paeth_png_decodes_fast(tmp_path: Path) -> None:
    rows, cols = 2000, 2000
    yy, xx = np.mgrid[0:rows, 0:cols]
    grey = ((xx // 7 + yy // 5) % 251).astype(np.uint8)[:, :, None]
    path = tmp_path / "big.png"
    path.write_bytes(encode_png(grey, 0, 8, filters=[4 if r % 2 else 3 for r in range(rows)]))
    read_image(path)  # JIT warm-up (or cache load)
    start = time.perf_counter()
    image = read_image(path)
    elapsed = time.perf_counter() - start
    np.testing.assert_array_equal(image.pixels, grey)
    assert elapsed < 1.5, f"2000x2000 Paeth/Average PNG took {elapsed:.2f} s"


# ------------------------------------------------------------------------------------------------------
# Cross-check against Pillow (installed with matplotlib in the dev extra); our code never uses it.
# ------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["L", "LA", "RGB", "RGBA", "P", "1", "I;16"])
def test_png_matches_pillow(mode: str, tmp_path: Path) -> None:
    pil = pytest.importorskip("PIL.Image")
    rows, cols = 37, 53
    yy, xx = np.mgrid[0:rows, 0:cols]
    base = ((xx * 5 + yy * 3) % 256).astype(np.uint8)
    noisy = (base + RNG.integers(0, 3, size=base.shape)).astype(np.uint8)
    if mode in ("L", "P"):
        img = pil.fromarray(noisy, "L")
        if mode == "P":
            img = img.convert("RGB").quantize(colors=60)
            img.info["transparency"] = 3
    elif mode == "1":
        img = pil.fromarray(noisy > 128).convert("1")
    elif mode == "I;16":
        img = pil.fromarray(noisy.astype(np.uint16) * 257 + 11)  # uint16 -> mode I;16
    else:
        planes = [noisy, base, 255 - noisy, (noisy // 2 + 100).astype(np.uint8)]
        stack = np.dstack(planes[: len(mode)]) if mode != "LA" else np.dstack([noisy, base])
        img = pil.fromarray(stack, mode)
    path = tmp_path / "pil.png"
    img.save(path, **({"transparency": 3} if mode == "P" else {}))
    ours = read_image(path)
    ref = pil.open(path)
    if mode == "P":
        expected = np.asarray(ref.convert("RGBA"))
    elif mode == "1":
        expected = np.asarray(ref.convert("L"))[:, :, None]
    elif mode == "I;16":
        expected = np.asarray(ref).astype(np.uint16)[:, :, None]
    else:
        expected = np.asarray(ref)
        expected = expected[:, :, None] if expected.ndim == 2 else expected
    np.testing.assert_array_equal(ours.pixels, expected)


def test_pillow_reads_our_writers(tmp_path: Path) -> None:
    pil = pytest.importorskip("PIL.Image")
    grey = RNG.integers(0, 256, size=(19, 31)).astype(np.uint8)
    rgba = RNG.integers(0, 256, size=(19, 31, 4)).astype(np.uint8)
    np.testing.assert_array_equal(np.asarray(pil.open(write_png(tmp_path / "g.png", grey))), grey)
    np.testing.assert_array_equal(np.asarray(pil.open(write_png(tmp_path / "c.png", rgba))), rgba)
    np.testing.assert_array_equal(np.asarray(pil.open(write_pgm(tmp_path / "g.pgm", grey))), grey)


# ------------------------------------------------------------------------------------------------------
# PGM / PPM
# ------------------------------------------------------------------------------------------------------


def test_pgm_round_trip_binary_ascii_and_16_bit(tmp_path: Path) -> None:
    grey = RNG.integers(0, 256, size=(13, 29)).astype(np.uint8)
    np.testing.assert_array_equal(read_pgm(write_pgm(tmp_path / "a.pgm", grey, comment="two\nlines")), grey)
    np.testing.assert_array_equal(read_pgm(write_pgm(tmp_path / "b.pgm", grey, ascii=True)), grey)
    wide = RNG.integers(0, 65536, size=(5, 7)).astype(np.uint16)
    back = read_pgm(write_pgm(tmp_path / "c.pgm", wide))
    assert back.dtype == np.uint16
    np.testing.assert_array_equal(back, wide)
    assert read_image(tmp_path / "c.pgm").maxval == 65535


def test_pgm_comments_anywhere_in_header_and_odd_maxval(tmp_path: Path) -> None:
    values = np.array([[0, 1023, 512], [7, 8, 9]], dtype=np.uint16)
    header = b"P5 # kind\n# a full comment line\n3 # width\n 2\n#max\n1023\n"
    (tmp_path / "m.pgm").write_bytes(header + values.astype(">u2").tobytes())
    image = read_image(tmp_path / "m.pgm")
    assert image.maxval == 1023
    np.testing.assert_array_equal(image.pixels[:, :, 0], values)
    np.testing.assert_allclose(image.lightness(), values / 1023.0)
    # a raster whose first byte is whitespace-like (10 = '\n', 32 = ' ') must not be eaten as header
    tricky = np.array([[10, 32, 35]], dtype=np.uint8)
    (tmp_path / "t.pgm").write_bytes(b"P5\n3 1\n255\n" + tricky.tobytes())
    np.testing.assert_array_equal(read_pgm(tmp_path / "t.pgm"), tricky)
    (tmp_path / "a.pgm").write_bytes(b"P2\n# c\n2 2 # dims\n15\n0 15 # row one\n 3\n4\n")
    np.testing.assert_array_equal(read_pgm(tmp_path / "a.pgm"), [[0, 15], [3, 4]])
    assert read_image(tmp_path / "a.pgm").maxval == 15


def test_ppm_colour_binary_and_ascii(tmp_path: Path) -> None:
    rgb = RNG.integers(0, 256, size=(3, 4, 3)).astype(np.uint8)
    (tmp_path / "c.ppm").write_bytes(b"P6\n4 3\n255\n" + rgb.tobytes())
    np.testing.assert_array_equal(read_image(tmp_path / "c.ppm").pixels, rgb)
    text = " ".join(str(v) for v in rgb.ravel())
    (tmp_path / "a.ppm").write_bytes(b"P3\n4 3\n255\n" + text.encode())
    image = read_image(tmp_path / "a.ppm")
    np.testing.assert_array_equal(image.pixels, rgb)
    np.testing.assert_allclose(image.lightness(), rgb.mean(axis=2) / 255.0)


@pytest.mark.parametrize(
    ("payload", "needle"),
    [
        (b"P5\n4 4\n255\n" + bytes(10), "truncated"),
        (b"P5\n4 4\n", "truncated pnm header"),
        (b"P5\n0 0\n255\n", "empty"),
        (b"P5\n2 2\n0\n" + bytes(4), "maxval"),
        (b"P5\n2 2\n70000\n" + bytes(8), "maxval"),
        (b"P5\nab 2\n255\n" + bytes(4), "header token"),
        (b"P2\n2 2\n255\n1 2 3\n", "truncated"),
        (b"P2\n2 2\n255\n1 x 3 4\n", "non-numeric"),
        (b"GIF89a....", "magic"),
        (b"", "magic"),
    ],
)
def test_bad_pnm_files(tmp_path: Path, payload: bytes, needle: str) -> None:
    path = tmp_path / "bad.pgm"
    path.write_bytes(payload)
    with pytest.raises(MapLoadError) as info:
        read_image(path)
    assert info.value.field == "image"
    assert needle in str(info.value).lower()


def test_missing_image_file(tmp_path: Path) -> None:
    with pytest.raises(MapLoadError, match="not found") as info:
        read_image(tmp_path / "nope.png")
    assert info.value.field == "image"


def test_writers_reject_bad_arrays(tmp_path: Path) -> None:
    with pytest.raises(ValueError):
        write_pgm(tmp_path / "x.pgm", np.zeros((2, 2), dtype=np.float32))
    with pytest.raises(ValueError):
        write_png(tmp_path / "x.png", np.zeros((2, 2, 5), dtype=np.uint8))


# ------------------------------------------------------------------------------------------------------
# Real public map images
# ------------------------------------------------------------------------------------------------------


def _shared_images() -> list[Path]:
    if not SHARED_MAPS.is_dir():
        return []
    return sorted(p for p in SHARED_MAPS.rglob("*") if p.suffix.lower() in (".png", ".pgm"))


@pytest.mark.skipif(not _shared_images(), reason="shared maps folder absent")
@pytest.mark.parametrize("path", _shared_images(), ids=lambda p: str(p.relative_to(SHARED_MAPS)))
def test_shared_map_images_match_pillow(path: Path) -> None:
    pil = pytest.importorskip("PIL.Image")
    ours = read_image(path)
    ref = np.asarray(pil.open(path))
    np.testing.assert_array_equal(ours.pixels, ref if ref.ndim == 3 else ref[:, :, None])
