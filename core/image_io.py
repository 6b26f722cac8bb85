"""Map image files: PGM/PPM (P2, P3, P5, P6; 8 and 16 bit) and PNG readers, PGM and PNG writers.

numpy + zlib only. Arrays are returned as stored: row 0 is the TOP of the picture.
"""

from __future__ import annotations

import re
import struct
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numba import njit

from .errors import MapLoadError

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"

# PNG colour type -> samples per pixel
_PNG_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}
_PNG_DEPTHS = {0: (1, 2, 4, 8, 16), 2: (8, 16), 3: (1, 2, 4, 8), 4: (8, 16), 6: (8, 16)}


@dataclass(frozen=True, eq=False)
class Image:
    """A decoded image. ``pixels`` is (rows, cols, channels) uint8 or uint16, row 0 = top;
    channels are 1 (grey), 2 (grey, alpha), 3 (RGB) or 4 (RGBA). ``maxval`` is full intensity."""

    pixels: np.ndarray
    maxval: int

    @property
    def rows(self) -> int:
        return int(self.pixels.shape[0])

    @property
    def cols(self) -> int:
        return int(self.pixels.shape[1])

    @property
    def channels(self) -> int:
        return int(self.pixels.shape[2])

    @property
    def has_alpha(self) -> bool:
        return self.channels in (2, 4)

    def lightness(self) -> np.ndarray:
        """Mean of the colour channels (alpha excluded) scaled to [0, 1], float64 (rows, cols)."""
        colour = self.pixels[:, :, : self.channels - 1] if self.has_alpha else self.pixels
        if colour.shape[2] == 1:
            mean = colour[:, :, 0].astype(np.float64)
        else:
            mean = colour.sum(axis=2, dtype=np.float64) / colour.shape[2]
        return np.minimum(mean / self.maxval, 1.0)

    def opacity(self) -> np.ndarray | None:
        """Alpha scaled to [0, 1] (1 = opaque), float64 (rows, cols); None without an alpha channel."""
        if not self.has_alpha:
            return None
        return np.minimum(self.pixels[:, :, -1].astype(np.float64) / self.maxval, 1.0)


def _read_bytes(path: str | Path) -> bytes:
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise MapLoadError("image", str(path), "image file not found") from None
    except OSError as exc:
        raise MapLoadError("image", str(path), f"cannot read image file: {exc}") from None


def read_image(path: str | Path) -> Image:
    """Decode a PNG or PNM (PGM/PPM) file, choosing the decoder from the file's magic bytes."""
    data = _read_bytes(path)
    if data.startswith(PNG_SIGNATURE):
        return decode_png(data, str(path))
    if len(data) >= 2 and data[:1] == b"P" and data[1:2] in b"2356":
        return decode_pnm(data, str(path))
    raise MapLoadError("image", str(path), "not a PNG or PGM/PPM file (unrecognised magic bytes)")


# ----------------------------------------------------------------------------------------------------
# PNM (PGM / PPM)
# ----------------------------------------------------------------------------------------------------

_WHITESPACE = b" \t\r\n\v\f"


def _pnm_header(data: bytes, where: str) -> tuple[list[int], int]:
    """Parse width, height, maxval after the magic; return them and the offset of the raster."""
    pos, values = 2, []
    n = len(data)
    while len(values) < 3:
        while pos < n and (data[pos] in _WHITESPACE or data[pos] == ord("#")):
            if data[pos] == ord("#"):
                end = data.find(b"\n", pos)
                pos = n if end < 0 else end + 1
            else:
                pos += 1
        start = pos
        while pos < n and data[pos] not in _WHITESPACE and data[pos] != ord("#"):
            pos += 1
        token = data[start:pos]
        if not token:
            raise MapLoadError("image", where, "truncated PNM header")
        if not token.isdigit():
            raise MapLoadError("image", where, f"bad PNM header token {token[:20]!r}")
        values.append(int(token))
    if pos >= n and data[1:2] in b"56":
        raise MapLoadError("image", where, "PNM file has no pixel data")
    return values, pos + 1  # exactly one whitespace byte separates the header from a binary raster


def decode_pnm(data: bytes, where: str = "<bytes>") -> Image:
    """Decode P2/P5 (grey) and P3/P6 (RGB) PNM bytes, 8 or 16 bit (big-endian), maxval 1..65535."""
    kind = data[1:2]
    channels = 3 if kind in b"36" else 1
    (width, height, maxval), offset = _pnm_header(data, where)
    if width <= 0 or height <= 0:
        raise MapLoadError("image", where, f"empty image ({width}x{height})")
    if not 0 < maxval < 65536:
        raise MapLoadError("image", where, f"PNM maxval {maxval} outside 1..65535")
    count = width * height * channels
    dtype = np.uint8 if maxval < 256 else np.uint16
    if kind in b"56":
        itemsize = 1 if maxval < 256 else 2
        raster = data[offset : offset + count * itemsize]
        if len(raster) < count * itemsize:
            raise MapLoadError(
                "image", where, f"truncated PNM raster: {len(raster)} of {count * itemsize} bytes"
            )
        values = np.frombuffer(raster, dtype=np.uint8 if itemsize == 1 else ">u2").astype(dtype)
    else:
        text = re.sub(rb"#[^\n]*", b" ", data[offset - 1 :])
        tokens = text.split()
        if len(tokens) < count:
            raise MapLoadError("image", where, f"truncated ASCII PNM raster: {len(tokens)} of {count} values")
        try:
            values = np.array([int(t) for t in tokens[:count]], dtype=np.int64)
        except ValueError:
            raise MapLoadError("image", where, "non-numeric value in ASCII PNM raster") from None
        if values.size and (values.min() < 0 or values.max() > 65535):
            raise MapLoadError("image", where, "ASCII PNM value outside 0..65535")
        values = values.astype(dtype)
    return Image(np.ascontiguousarray(values.reshape(height, width, channels)), maxval)


def read_pgm(path: str | Path) -> np.ndarray:
    """Read a P2/P5 PGM as stored (row 0 = top): uint8 if maxval <= 255, else uint16 raw values.

    The maxval is not applied; use :func:`read_image` to get it."""
    data = _read_bytes(path)
    if data[:2] not in (b"P2", b"P5"):
        raise MapLoadError("image", str(path), "not a P2/P5 PGM file")
    return decode_pnm(data, str(path)).pixels[:, :, 0]


def write_pgm(path: str | Path, array: np.ndarray, *, ascii: bool = False, comment: str = "") -> Path:
    """Write a 2-D uint8 (maxval 255) or uint16 (maxval 65535) array as P5 (or P2 if ``ascii``)."""
    arr = np.asarray(array)
    if arr.ndim != 2 or arr.size == 0:
        raise ValueError(f"write_pgm needs a non-empty 2-D array, got shape {arr.shape}")
    if arr.dtype not in (np.uint8, np.uint16):
        raise ValueError(f"write_pgm needs uint8 or uint16, got {arr.dtype}")
    maxval = 255 if arr.dtype == np.uint8 else 65535
    rows, cols = arr.shape
    header = f"{'P2' if ascii else 'P5'}\n"
    if comment:
        header += "".join(f"# {line}\n" for line in comment.splitlines())
    header += f"{cols} {rows}\n{maxval}\n"
    if ascii:
        body = "\n".join(" ".join(str(int(v)) for v in row) for row in arr).encode() + b"\n"
    else:
        body = np.ascontiguousarray(arr, dtype=">u2" if maxval > 255 else np.uint8).tobytes()
    out = Path(path)
    out.write_bytes(header.encode("ascii") + body)
    return out


# ----------------------------------------------------------------------------------------------------
# PNG
# ----------------------------------------------------------------------------------------------------


@njit(cache=True, nogil=True)
def _png_unfilter(raw: np.ndarray, rows: int, stride: int, bpp: int, out: np.ndarray) -> int:
    """Undo PNG row filters of ``raw`` (rows * (1 + stride) bytes) into ``out`` (rows, stride).

    Returns -1 on success or the index of the first row with an invalid filter type."""
    for r in range(rows):
        base = r * (stride + 1)
        ftype = raw[base]
        src = base + 1
        if ftype == 0:
            for i in range(stride):
                out[r, i] = raw[src + i]
        elif ftype == 1:
            for i in range(stride):
                left = np.int32(out[r, i - bpp]) if i >= bpp else np.int32(0)
                out[r, i] = (np.int32(raw[src + i]) + left) & 0xFF
        elif ftype == 2:
            for i in range(stride):
                up = np.int32(out[r - 1, i]) if r > 0 else np.int32(0)
                out[r, i] = (np.int32(raw[src + i]) + up) & 0xFF
        elif ftype == 3:
            for i in range(stride):
                left = np.int32(out[r, i - bpp]) if i >= bpp else np.int32(0)
                up = np.int32(out[r - 1, i]) if r > 0 else np.int32(0)
                out[r, i] = (np.int32(raw[src + i]) + ((left + up) >> 1)) & 0xFF
        elif ftype == 4:
            for i in range(stride):
                a = np.int32(out[r, i - bpp]) if i >= bpp else np.int32(0)
                b = np.int32(out[r - 1, i]) if r > 0 else np.int32(0)
                c = np.int32(out[r - 1, i - bpp]) if (r > 0 and i >= bpp) else np.int32(0)
                p = a + b - c
                pa = abs(p - a)
                pb = abs(p - b)
                pc = abs(p - c)
                if pa <= pb and pa <= pc:
                    pred = a
                elif pb <= pc:
                    pred = b
                else:
                    pred = c
                out[r, i] = (np.int32(raw[src + i]) + pred) & 0xFF
        else:
            return r
    return -1


def _png_chunks(data: bytes, where: str) -> list[tuple[bytes, bytes]]:
    chunks: list[tuple[bytes, bytes]] = []
    pos = len(PNG_SIGNATURE)
    while pos < len(data):
        if pos + 8 > len(data):
            raise MapLoadError("image", where, "truncated PNG chunk header")
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        ctype = data[pos + 4 : pos + 8]
        end = pos + 12 + length
        if end > len(data):
            raise MapLoadError("image", where, f"truncated PNG chunk {ctype!r}")
        body = data[pos + 8 : pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length : end])
        critical = not (ctype[0] & 0x20)
        if zlib.crc32(ctype + body) != crc:
            if critical:
                raise MapLoadError("image", where, f"PNG chunk {ctype!r} fails its CRC check (corrupt file)")
        else:
            chunks.append((ctype, body))
        pos = end
        if ctype == b"IEND":
            break
    return chunks


def decode_png(data: bytes, where: str = "<bytes>") -> Image:
    """Decode non-interlaced PNG bytes: grey (1-16 bit), RGB, palette (1-8 bit, tRNS), grey+alpha, RGBA.

    Sub-byte greys are scaled to 0..255; palettes expand to RGB (RGBA with tRNS); a tRNS colour key
    on grey/RGB images adds an alpha channel."""
    if not data.startswith(PNG_SIGNATURE):
        raise MapLoadError("image", where, "not a PNG file")
    chunks = _png_chunks(data, where)
    if not chunks or chunks[0][0] != b"IHDR" or len(chunks[0][1]) != 13:
        raise MapLoadError("image", where, "PNG does not start with a valid IHDR chunk")
    width, height, depth, ctype, compression, filtering, interlace = struct.unpack(">IIBBBBB", chunks[0][1])
    if width == 0 or height == 0:
        raise MapLoadError("image", where, f"empty image ({width}x{height})")
    if ctype not in _PNG_CHANNELS or depth not in _PNG_DEPTHS[ctype]:
        raise MapLoadError("image", where, f"unsupported PNG colour type {ctype} with bit depth {depth}")
    if compression != 0 or filtering != 0:
        raise MapLoadError("image", where, "unknown PNG compression or filter method")
    if interlace == 1:
        raise MapLoadError("image", where, "Adam7-interlaced PNG is not supported; re-save it non-interlaced")
    if interlace != 0:
        raise MapLoadError("image", where, f"unknown PNG interlace method {interlace}")

    palette = trns = None
    idat: list[bytes] = []
    for name, body in chunks[1:]:
        if name == b"PLTE":
            if len(body) % 3 or not body:
                raise MapLoadError("image", where, "PNG PLTE chunk length is not a multiple of 3")
            palette = np.frombuffer(body, dtype=np.uint8).reshape(-1, 3)
        elif name == b"tRNS":
            trns = body
        elif name == b"IDAT":
            idat.append(body)
        elif name == b"IEND":
            break
        elif not (name[0] & 0x20):
            raise MapLoadError("image", where, f"unknown critical PNG chunk {name!r}")
    if not idat:
        raise MapLoadError("image", where, "PNG has no IDAT chunk")
    if ctype == 3 and palette is None:
        raise MapLoadError("image", where, "palette PNG without a PLTE chunk")

    try:
        raw = zlib.decompressobj().decompress(b"".join(idat))
    except zlib.error as exc:
        raise MapLoadError("image", where, f"corrupt PNG image data: {exc}") from None
    channels = _PNG_CHANNELS[ctype]
    bits = channels * depth
    stride = (width * bits + 7) // 8
    bpp = max(1, bits // 8)
    need = height * (stride + 1)
    if len(raw) < need:
        raise MapLoadError("image", where, f"truncated PNG image data: {len(raw)} of {need} bytes")
    rows = np.empty((height, stride), dtype=np.uint8)
    bad = _png_unfilter(np.frombuffer(raw, dtype=np.uint8, count=need), height, stride, bpp, rows)
    if bad >= 0:
        raise MapLoadError("image", where, f"invalid PNG filter type in row {bad}")

    if depth == 16:
        samples = rows.view(">u2").astype(np.uint16).reshape(height, width, channels)
        maxval = 65535
    elif depth == 8:
        samples = rows.reshape(height, width, channels)
        maxval = 255
    else:
        per_byte = 8 // depth
        shifts = np.arange(8 - depth, -1, -depth, dtype=np.uint8)
        unpacked = (rows[:, :, None] >> shifts) & np.uint8((1 << depth) - 1)
        samples = unpacked.reshape(height, stride * per_byte)[:, :width, None]
        maxval = (1 << depth) - 1

    if ctype == 3:
        index = samples[:, :, 0]
        if int(index.max()) >= len(palette):
            raise MapLoadError("image", where, "PNG palette index out of range")
        if trns is not None:
            alpha = np.full(len(palette), 255, dtype=np.uint8)
            count = min(len(trns), len(palette))
            alpha[:count] = np.frombuffer(trns[:count], dtype=np.uint8)
            table = np.concatenate([palette, alpha[:, None]], axis=1)
        else:
            table = palette
        return Image(np.ascontiguousarray(table[index]), 255)

    transparent = None
    if trns is not None and ctype in (0, 2):
        key = np.frombuffer(trns[: 2 * channels], dtype=">u2").astype(np.int64)
        if key.size == channels:  # a colour key: pixels equal to it are fully transparent
            transparent = np.all(samples.astype(np.int64) == key, axis=2)
    if depth < 8:
        samples = samples * np.uint8(255 // maxval)
        maxval = 255
    if transparent is not None:
        alpha = np.where(transparent, 0, maxval).astype(samples.dtype)
        samples = np.concatenate([samples, alpha[:, :, None]], axis=2)
    return Image(np.ascontiguousarray(samples), maxval)


def read_png(path: str | Path) -> np.ndarray:
    """Read a PNG as stored (row 0 = top): (rows, cols) for grey, else (rows, cols, channels);
    uint8, or uint16 for 16-bit files. Palette images are expanded to RGB(A)."""
    data = _read_bytes(path)
    pixels = decode_png(data, str(path)).pixels
    return pixels[:, :, 0] if pixels.shape[2] == 1 else pixels


def _png_chunk(ctype: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + ctype + body + struct.pack(">I", zlib.crc32(ctype + body))


def write_png(path: str | Path, array: np.ndarray) -> Path:
    """Write a uint8 image as an 8-bit PNG (filter 0): (rows, cols) grey, or (rows, cols, 2|3|4)
    grey+alpha / RGB / RGBA."""
    arr = np.asarray(array)
    if arr.dtype != np.uint8 or arr.size == 0:
        raise ValueError(f"write_png needs a non-empty uint8 array, got {arr.dtype} {arr.shape}")
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3 or arr.shape[2] not in (1, 2, 3, 4):
        raise ValueError(f"write_png needs (rows, cols[, 2|3|4]), got shape {arr.shape}")
    rows, cols, channels = arr.shape
    ctype = {1: 0, 2: 4, 3: 2, 4: 6}[channels]
    scan = np.zeros((rows, 1 + cols * channels), dtype=np.uint8)
    scan[:, 1:] = arr.reshape(rows, cols * channels)
    ihdr = struct.pack(">IIBBBBB", cols, rows, 8, ctype, 0, 0, 0)
    payload = (
        PNG_SIGNATURE
        + _png_chunk(b"IHDR", ihdr)
        + _png_chunk(b"IDAT", zlib.compress(scan.tobytes(), 6))
        + _png_chunk(b"IEND", b"")
    )
    out = Path(path)
    out.write_bytes(payload)
    return out
