"""Occupancy grid maps: the GridMap type, ROS map_server YAML + image loading/saving, MovingAI grids.

Semantics follow the ROS / Nav2 map_server (see docs/maps.md). Row 0 of a GridMap is the map's
LOWEST y: images are stored top row first, so they are flipped on load and on save.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from numba import njit

from .errors import InputError, MapLoadError, OutOfMapError, require_finite
from .image_io import Image, read_image, write_pgm
from .obstacle_clip import HUGE_CELLS, ExactFrame, clip_polygon, disc_row_spans

#: PyYAML's libyaml parser when it is built with it (ten times the pure-Python one on a plant file)
YAML_LOADER = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def load_yaml(text: str) -> Any:
    """``yaml.safe_load`` with :data:`YAML_LOADER`."""
    return yaml.load(text, Loader=YAML_LOADER)  # noqa: S506 - a safe loader

MODES = ("trinary", "scale", "raw")

# Pixel values written by save_ros_map (the values Nav2's map saver writes in trinary mode).
PGM_OCCUPIED, PGM_FREE, PGM_UNKNOWN = 0, 254, 205
SAVE_OCCUPIED_THRESH, SAVE_FREE_THRESH = 0.65, 0.196

# Cell classes produced by classify_pixels.
FREE, OCCUPIED, UNKNOWN = 0, 1, -1

_EPS = 1e-9  # grid cells are grown by this much (in cells) when rasterising shapes: conservative


def _readonly(arr: np.ndarray) -> np.ndarray:
    view = arr.view()
    view.flags.writeable = False
    return view


def _as_mask(field: str, value: Any, shape: tuple[int, ...] | None = None) -> np.ndarray:
    try:
        arr = np.asarray(value)
    except Exception:  # noqa: BLE001 - anything numpy cannot take is bad input
        raise InputError(field, type(value).__name__, "must be a 2-D array") from None
    if arr.ndim != 2 or arr.size == 0:
        raise InputError(field, getattr(arr, "shape", None), "must be a non-empty 2-D array")
    if shape is not None and arr.shape != shape:
        raise InputError(field, arr.shape, f"shape must match occupied {shape}")
    if arr.dtype == np.bool_:
        arr = arr.astype(np.uint8)
    elif arr.dtype != np.uint8:
        if not (np.issubdtype(arr.dtype, np.number) and np.all(np.isfinite(arr))):
            raise InputError(field, str(arr.dtype), "must hold finite numbers (non-zero = set)")
        arr = (arr != 0).astype(np.uint8)
    elif arr.size and int(arr.max()) > 1:
        arr = (arr != 0).astype(np.uint8)
    return _readonly(np.ascontiguousarray(arr))


@dataclass(frozen=True, eq=False, repr=False)
class GridMap:
    """An immutable occupancy grid. ``occupied`` is uint8 (rows, cols), 1 = obstacle, C-contiguous and
    read-only; row 0 is the lowest y. ``origin_*`` is the world pose of the lower-left corner of
    cell (0, 0), as the ROS YAML ``origin``. ``unknown`` marks cells that were unknown in the file."""

    occupied: np.ndarray
    resolution: float
    origin_x: float = 0.0
    origin_y: float = 0.0
    origin_yaw: float = 0.0
    source: str = ""
    unknown: np.ndarray | None = None

    def __post_init__(self) -> None:
        occupied = _as_mask("occupied", self.occupied)
        resolution = _finite("resolution", self.resolution)
        if resolution <= 0.0:
            raise InputError("resolution", self.resolution, "must be > 0")
        set_ = object.__setattr__
        set_(self, "occupied", occupied)
        set_(self, "resolution", resolution)
        for name in ("origin_x", "origin_y", "origin_yaw"):
            set_(self, name, _finite(name, getattr(self, name)))
        set_(self, "source", str(self.source))
        if self.unknown is not None:
            set_(self, "unknown", _as_mask("unknown", self.unknown, occupied.shape))

    def __repr__(self) -> str:
        return (
            f"GridMap({self.rows}x{self.cols} cells @ {self.resolution} m, origin=({self.origin_x}, "
            f"{self.origin_y}, {self.origin_yaw}), source={self.source!r})"
        )

    # -- shape ---------------------------------------------------------------------------------------
    @property
    def rows(self) -> int:
        return int(self.occupied.shape[0])

    @property
    def cols(self) -> int:
        return int(self.occupied.shape[1])

    @property
    def width_m(self) -> float:
        """Extent along the local x axis (columns), metres."""
        return self.cols * self.resolution

    @property
    def height_m(self) -> float:
        """Extent along the local y axis (rows), metres."""
        return self.rows * self.resolution

    @property
    def origin(self) -> tuple[float, float, float]:
        return (self.origin_x, self.origin_y, self.origin_yaw)

    # -- frames --------------------------------------------------------------------------------------
    def world_to_local(self, x: float, y: float, theta: float = 0.0) -> tuple[float, float, float]:
        """World pose -> grid-local pose: subtract the origin, rotate by -origin_yaw (theta not wrapped)."""
        c, s = math.cos(self.origin_yaw), math.sin(self.origin_yaw)
        dx, dy = x - self.origin_x, y - self.origin_y
        return (c * dx + s * dy, -s * dx + c * dy, theta - self.origin_yaw)

    def local_to_world(self, x: float, y: float, theta: float = 0.0) -> tuple[float, float, float]:
        """Grid-local pose -> world pose (inverse of :meth:`world_to_local`)."""
        c, s = math.cos(self.origin_yaw), math.sin(self.origin_yaw)
        return (self.origin_x + c * x - s * y, self.origin_y + s * x + c * y, theta + self.origin_yaw)

    def poses_world_to_local(self, poses: np.ndarray) -> np.ndarray:
        """(N, >=3) world poses -> local poses (float64 copy; columns after the third are copied).
        The arithmetic of :meth:`world_to_local` per pose, on both columns at once."""
        out = _pose_array(poses)
        c, s = math.cos(self.origin_yaw), math.sin(self.origin_yaw)
        rows_to_local(out, self.origin_x, self.origin_y, c, s, self.origin_yaw)
        return out

    def poses_local_to_world(self, poses: np.ndarray) -> np.ndarray:
        """(N, >=3) local poses -> world poses (float64 copy; columns after the third are copied).
        The arithmetic of :meth:`local_to_world` per pose (``a - s y`` as ``a + (-s) y``, which
        IEEE defines as the same), on both columns at once."""
        out = _pose_array(poses)
        c, s = math.cos(self.origin_yaw), math.sin(self.origin_yaw)
        rows_to_world(out, self.origin_x, self.origin_y, c, s, self.origin_yaw)
        return out

    def _local_cell(self, x: float, y: float) -> tuple[float, float]:
        lx, ly, _ = self.world_to_local(x, y)
        return math.floor(ly / self.resolution), math.floor(lx / self.resolution)

    def contains(self, x: float, y: float) -> bool:
        """True if the world point lies on the grid (in some cell)."""
        if not (math.isfinite(x) and math.isfinite(y)):
            return False
        row, col = self._local_cell(x, y)
        return 0 <= row < self.rows and 0 <= col < self.cols

    def cell_of(self, x: float, y: float) -> tuple[int, int]:
        """(row, col) of the cell holding a world point; OutOfMapError if it is off the grid."""
        if not self.contains(x, y):
            raise OutOfMapError("point", (x, y), f"outside the {self.width_m:g} x {self.height_m:g} m map")
        row, col = self._local_cell(x, y)
        return int(row), int(col)

    def cell_center(self, row: int, col: int) -> tuple[float, float]:
        """World (x, y) of the centre of cell (row, col)."""
        x, y, _ = self.local_to_world((col + 0.5) * self.resolution, (row + 0.5) * self.resolution)
        return x, y

    # -- construction ----------------------------------------------------------------------------------
    @classmethod
    def from_array(
        cls,
        occupied: np.ndarray,
        resolution: float,
        origin: Sequence[float] = (0.0, 0.0, 0.0),
        *,
        unknown: np.ndarray | None = None,
        source: str = "",
    ) -> GridMap:
        """Build a grid from an array already in grid order (row 0 = lowest y); non-zero = obstacle."""
        origin_xyz = _origin("origin", origin)
        return cls(occupied, resolution, *origin_xyz, source=source, unknown=unknown)

    def with_obstacles(
        self,
        circles: Iterable[Sequence[float]] = (),
        polygons: Iterable[Sequence[Sequence[float]]] = (),
    ) -> GridMap:
        """A copy with extra world-frame obstacles: discs ``(x, y, r)`` and polygons ``[[x, y], ...]``.

        A cell becomes occupied when its square touches the shape (conservative); those cells stop
        being unknown. Any finite shape is honoured: one covering the grid marks every cell, parts off
        the grid are ignored; shapes larger than the grid by far are clipped to it exactly first."""
        discs, spans = _discs_local(self, circles)
        vertices, offsets = _polygons_local(self, polygons)
        if len(discs) == 0 and not spans and len(offsets) == 1:
            return self
        marks = np.zeros(self.occupied.shape, dtype=np.uint8)
        if len(discs):
            _raster_discs(discs, marks)
        for row, c0, c1 in spans:
            marks[row, c0 : c1 + 1] = 1
        if len(offsets) > 1:
            _raster_polygons(vertices, offsets, marks)
        occupied = self.occupied | marks
        unknown = None if self.unknown is None else self.unknown & (marks ^ np.uint8(1))
        return replace(self, occupied=occupied, unknown=unknown)

    def exact_frame(self) -> ExactFrame:
        """The world -> cell transform in exact rationals (for clipping huge shapes)."""
        return ExactFrame.of(self.origin_x, self.origin_y, self.origin_yaw, self.resolution)


_finite = require_finite


def _origin(field: str, value: Any) -> tuple[float, float, float]:
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence | np.ndarray) or len(value) != 3:
        raise InputError(field, value, "must be 3 numbers [x, y, yaw]")
    return tuple(_finite(field, v) for v in value)  # type: ignore[return-value]


def _pose_array(poses: np.ndarray) -> np.ndarray:
    arr = np.array(poses, dtype=np.float64, order="C")  # C order: one specialisation of the frame kernels
    if arr.ndim != 2 or arr.shape[1] < 3:
        raise InputError("poses", getattr(arr, "shape", None), "must be an (N, >=3) array of poses")
    return arr


@njit(cache=True, nogil=True)
def rows_to_local(out: np.ndarray, ox: float, oy: float, c: float, s: float, yaw: float) -> None:
    """In place, per row: ``GridMap.world_to_local``'s arithmetic (c dx + s dy, (-s) dx + c dy)."""
    ms = -s
    for i in range(out.shape[0]):
        dx = out[i, 0] - ox
        dy = out[i, 1] - oy
        out[i, 0] = dx * c + dy * s
        out[i, 1] = dx * ms + dy * c
        out[i, 2] -= yaw


@njit(cache=True, nogil=True)
def rows_to_world(out: np.ndarray, ox: float, oy: float, c: float, s: float, yaw: float) -> None:
    """In place, per row: ``GridMap.local_to_world``'s arithmetic (``a - s y`` as ``a + (-s) y``,
    which IEEE defines as the same)."""
    ms = -s
    for i in range(out.shape[0]):
        x = out[i, 0]
        y = out[i, 1]
        out[i, 0] = (ox + x * c) + y * ms
        out[i, 1] = (oy + x * s) + y * c
        out[i, 2] += yaw


# -- obstacle rasterisation ----------------------------------------------------------------------------


def _discs_local(
    grid: GridMap, circles: Iterable[Sequence[float]]
) -> tuple[np.ndarray, list[tuple[int, int, int]]]:
    """Discs in cell units for the float rasteriser, and exact (row, c0, c1) spans of huge discs."""
    out, spans = [], []
    frame = None
    for i, circle in enumerate(circles):
        field = f"circles[{i}]"
        if isinstance(circle, (str, bytes)) or len(circle) != 3:
            raise InputError(field, circle, "must be (x, y, radius)")
        x, y, r = (_finite(field, v) for v in circle)
        if r <= 0.0:
            raise InputError(field, circle, "radius must be > 0")
        lx, ly, _ = grid.world_to_local(x, y)  # Python floats: overflow gives inf, never a warning
        local = (lx / grid.resolution, ly / grid.resolution, r / grid.resolution)
        if all(abs(v) <= HUGE_CELLS for v in local):  # False for inf and NaN
            out.append(local)
        else:
            frame = frame or grid.exact_frame()
            spans.extend(disc_row_spans(frame, x, y, r, _EPS, grid.rows, grid.cols))
    return np.array(out, dtype=np.float64).reshape(-1, 3), spans


def _points_to_cells(grid: GridMap, pts: np.ndarray) -> np.ndarray:
    """(N, 2) world points -> grid-local points in cell units (the transform of poses_world_to_local)."""
    c, s = math.cos(grid.origin_yaw), math.sin(grid.origin_yaw)
    dx, dy = pts[:, 0] - grid.origin_x, pts[:, 1] - grid.origin_y
    local = np.empty_like(pts)
    local[:, 0] = c * dx + s * dy
    local[:, 1] = -s * dx + c * dy
    local /= grid.resolution
    return local


def _polygons_local(
    grid: GridMap, polygons: Iterable[Sequence[Sequence[float]]]
) -> tuple[np.ndarray, np.ndarray]:
    """Polygon vertices in cell units (huge polygons clipped to the grid first) and their offsets."""
    chunks, offsets = [], [0]
    frame = None
    for i, polygon in enumerate(polygons):
        field = f"polygons[{i}]"
        try:
            pts = np.array(polygon, dtype=np.float64)
        except (TypeError, ValueError, OverflowError):
            raise InputError(field, polygon, "must be a list of [x, y] points") from None
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 3:
            raise InputError(field, polygon, "must be a list of at least 3 [x, y] points")
        if not np.all(np.isfinite(pts)):
            raise InputError(field, polygon, "must contain finite numbers")
        with np.errstate(over="ignore", invalid="ignore"):  # overflow to inf sends it to the exact clip
            local = _points_to_cells(grid, pts)
        if not np.abs(local).max() <= HUGE_CELLS:  # also true for inf and NaN (NaN <= x is False)
            frame = frame or grid.exact_frame()
            local = clip_polygon(frame, pts, grid.rows, grid.cols)
            if len(local) == 0:
                continue
        chunks.append(local)
        offsets.append(offsets[-1] + len(local))
    vertices = np.concatenate(chunks) if chunks else np.zeros((0, 2))
    return np.ascontiguousarray(vertices), np.array(offsets, dtype=np.int64)


@njit(cache=True, nogil=True)
def _index(value: float, top: int) -> int:
    """floor(value) clamped to [-1, top + 1] in float before the integer conversion (no overflow)."""
    return int(min(max(math.floor(value), -1.0), top + 1.0))


@njit(cache=True, nogil=True)
def _index_up(value: float, top: int) -> int:
    """ceil(value) clamped like :func:`_index`."""
    return int(min(max(math.ceil(value), -1.0), top + 1.0))


@njit(cache=True, nogil=True)
def _raster_discs(discs: np.ndarray, marks: np.ndarray) -> None:
    """Mark every cell whose (closed, slightly grown) square meets a disc; discs in cell units."""
    rows, cols = marks.shape
    for k in range(discs.shape[0]):
        cx, cy, r = discs[k, 0], discs[k, 1], discs[k, 2] + _EPS
        r0 = max(0, _index(cy - r, rows))
        r1 = min(rows - 1, _index(cy + r, rows))
        for row in range(r0, r1 + 1):
            dy = max(0.0, row - cy, cy - (row + 1.0))
            if dy > r:
                continue
            half = math.sqrt((r - dy) * (r + dy))
            c0 = max(0, _index(cx - half, cols))
            c1 = min(cols - 1, _index(cx + half, cols))
            for col in range(c0, c1 + 1):
                marks[row, col] = 1


@njit(cache=True, nogil=True)
def _mark_rows(marks: np.ndarray, col: int, ya: float, yb: float) -> None:
    rows = marks.shape[0]
    lo, hi = (ya, yb) if ya <= yb else (yb, ya)
    r0 = max(0, _index(lo - _EPS, rows))
    r1 = min(rows - 1, _index(hi + _EPS, rows))
    for row in range(r0, r1 + 1):
        marks[row, col] = 1


@njit(cache=True, nogil=True)
def _raster_edge(marks: np.ndarray, xa: float, ya: float, xb: float, yb: float) -> None:
    """Mark every cell whose square meets segment a-b (cell units): walk the column strips it crosses."""
    cols = marks.shape[1]
    if xa > xb:
        xa, ya, xb, yb = xb, yb, xa, ya
    c0 = max(0, _index(xa - _EPS, cols))
    c1 = min(cols - 1, _index(xb + _EPS, cols))
    dx = xb - xa
    for col in range(c0, c1 + 1):
        lo = max(xa, col - _EPS)
        hi = min(xb, col + 1.0 + _EPS)
        if lo > hi:
            continue
        if dx <= 1e-12:
            _mark_rows(marks, col, ya, yb)
        else:
            t_lo = (lo - xa) / dx
            t_hi = (hi - xa) / dx
            _mark_rows(marks, col, ya + t_lo * (yb - ya), ya + t_hi * (yb - ya))


@njit(cache=True, nogil=True)
def _raster_polygons(vertices: np.ndarray, offsets: np.ndarray, marks: np.ndarray) -> None:
    """Mark cells meeting each polygon: boundary cells by edge walking, interior cells by an
    even-odd scanline through cell centres. Vertices in cell units, polygon k = offsets[k]:offsets[k+1]."""
    rows, cols = marks.shape
    crossings = np.empty(vertices.shape[0] + 1, dtype=np.float64)
    for k in range(offsets.shape[0] - 1):
        start, stop = offsets[k], offsets[k + 1]
        n = stop - start
        ymin, ymax = np.inf, -np.inf
        for i in range(n):
            a = start + i
            b = start + (i + 1) % n
            _raster_edge(marks, vertices[a, 0], vertices[a, 1], vertices[b, 0], vertices[b, 1])
            ymin = min(ymin, vertices[a, 1])
            ymax = max(ymax, vertices[a, 1])
        r0 = max(0, _index(ymin, rows))
        r1 = min(rows - 1, _index(ymax, rows))
        for row in range(r0, r1 + 1):
            yc = row + 0.5
            m = 0
            for i in range(n):
                a = start + i
                b = start + (i + 1) % n
                ya, yb = vertices[a, 1], vertices[b, 1]
                if (ya <= yc < yb) or (yb <= yc < ya):
                    xa, xb = vertices[a, 0], vertices[b, 0]
                    crossings[m] = xa + (yc - ya) / (yb - ya) * (xb - xa)
                    m += 1
            if m < 2:
                continue
            xs = np.sort(crossings[:m])
            for j in range(0, m - 1, 2):
                c0 = max(0, _index_up(xs[j] - 0.5, cols))
                c1 = min(cols - 1, _index(xs[j + 1] - 0.5, cols))
                for col in range(c0, c1 + 1):
                    marks[row, col] = 1


# -- ROS map_server ------------------------------------------------------------------------------------


@dataclass(frozen=True)
class MapMetadata:
    """The parsed, validated content of a ROS map YAML."""

    yaml_path: Path
    image: Path
    resolution: float
    origin: tuple[float, float, float]
    negate: bool
    occupied_thresh: float
    free_thresh: float
    mode: str


def read_map_yaml(yaml_path: str | Path) -> MapMetadata:
    """Parse and validate a ROS map_server YAML; MapLoadError names the offending key."""
    path = Path(yaml_path).expanduser()
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MapLoadError("yaml_path", str(path), "map YAML file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MapLoadError("yaml_path", str(path), f"cannot read map YAML: {exc}") from None
    try:
        doc = load_yaml(text)
    except yaml.YAMLError as exc:
        raise MapLoadError("yaml_path", str(path), f"invalid YAML: {exc}") from None
    if not isinstance(doc, dict):
        raise MapLoadError("yaml_path", str(path), "map YAML must be a mapping of keys to values")

    def need(key: str) -> Any:
        if key not in doc or doc[key] is None:
            raise MapLoadError(key, None, f"missing required key '{key}' in {path}")
        return doc[key]

    image = need("image")
    if not isinstance(image, str) or not image.strip():
        raise MapLoadError("image", image, "must be a non-empty file name")
    image_path = Path(image).expanduser()
    if not image_path.is_absolute():
        image_path = path.resolve().parent / image_path

    resolution = _map_number("resolution", need("resolution"))
    if resolution <= 0.0:
        raise MapLoadError("resolution", doc["resolution"], "must be > 0 metres per cell")

    raw_origin = need("origin")
    if not isinstance(raw_origin, list) or len(raw_origin) != 3:
        raise MapLoadError("origin", raw_origin, "must be a list of 3 numbers [x, y, yaw]")
    origin = tuple(_map_number("origin", v) for v in raw_origin)

    occupied_thresh = _map_number("occupied_thresh", need("occupied_thresh"))
    free_thresh = _map_number("free_thresh", need("free_thresh"))
    for key, value in (("occupied_thresh", occupied_thresh), ("free_thresh", free_thresh)):
        if not 0.0 <= value <= 1.0:
            raise MapLoadError(key, value, "must be within [0, 1]")
    if free_thresh >= occupied_thresh:
        raise MapLoadError("free_thresh", free_thresh, f"must be < occupied_thresh ({occupied_thresh})")

    negate = doc.get("negate", 0)
    if isinstance(negate, bool):
        negate_flag = negate
    elif isinstance(negate, int) and negate in (0, 1):
        negate_flag = bool(negate)
    else:
        raise MapLoadError("negate", negate, "must be 0, 1, true or false")

    mode = doc.get("mode", "trinary")
    if not isinstance(mode, str) or mode.strip().lower() not in MODES:
        raise MapLoadError("mode", mode, f"must be one of {', '.join(MODES)}")

    return MapMetadata(
        yaml_path=path.resolve(),
        image=image_path,
        resolution=resolution,
        origin=origin,  # type: ignore[arg-type]
        negate=negate_flag,
        occupied_thresh=occupied_thresh,
        free_thresh=free_thresh,
        mode=mode.strip().lower(),
    )


def _map_number(field: str, value: Any) -> float:
    try:
        return _finite(field, value)
    except InputError as exc:
        raise MapLoadError(exc.field, exc.value, exc.message) from None


def classify_pixels(image: Image, meta: MapMetadata) -> np.ndarray:
    """map_server classes per pixel (image order, row 0 = top): int8 1 occupied, 0 free, -1 unknown.

    trinary: shade = mean(R, G, B[, alpha]) (Nav2 averages alpha in); occ = 1 - shade (shade if
    negate); occ > occupied_thresh -> occupied, occ < free_thresh -> free, else unknown.
    scale: same without alpha in the mean; any non-opaque pixel is unknown; cells between the
    thresholds (graded in Nav2) are unknown here. raw: v = round(255 * shade) is an occupancy in
    percent (negate ignored, as Nav2); v > 100 is unknown, else v / 100 is thresholded as above."""
    shade = image.lightness()
    opacity = image.opacity()
    if meta.mode == "trinary" and opacity is not None:
        shade = (3.0 * shade + opacity) / 4.0
    classes = np.full(shade.shape, UNKNOWN, dtype=np.int8)
    if meta.mode == "raw":
        percent = np.rint(shade * 255.0)
        occ = np.where(percent <= 100.0, percent / 100.0, np.nan)
    else:
        occ = shade if meta.negate else 1.0 - shade
    classes[occ > meta.occupied_thresh] = OCCUPIED
    classes[occ < meta.free_thresh] = FREE
    if meta.mode == "scale" and opacity is not None:
        classes[opacity < 1.0] = UNKNOWN
    return classes


def load_ros_map(yaml_path: str | Path, *, unknown_is_obstacle: bool = True) -> GridMap:
    """Load a ROS map_server map (YAML + PGM/PNG) unmodified; unknown cells are obstacles by default."""
    meta = read_map_yaml(yaml_path)
    image = read_image(meta.image)
    classes = np.flipud(classify_pixels(image, meta))  # row 0 = the map's bottom
    unknown = classes == UNKNOWN
    occupied = classes == OCCUPIED
    if unknown_is_obstacle:
        occupied |= unknown
    return GridMap(
        occupied=np.ascontiguousarray(occupied, dtype=np.uint8),
        resolution=meta.resolution,
        origin_x=meta.origin[0],
        origin_y=meta.origin[1],
        origin_yaw=meta.origin[2],
        source=str(meta.yaml_path),
        unknown=np.ascontiguousarray(unknown, dtype=np.uint8),
    )


def save_ros_map(grid: GridMap, yaml_path: str | Path, image_name: str | None = None) -> Path:
    """Write ``grid`` as a trinary ROS map: PGM (0 occupied, 254 free, 205 unknown) and its YAML.

    ``image_name`` is relative to the YAML's folder (default: the YAML's stem + '.pgm'). Returns the
    YAML path."""
    out = Path(yaml_path)
    name = image_name or out.with_suffix(".pgm").name
    pixels = np.where(grid.occupied != 0, PGM_OCCUPIED, PGM_FREE).astype(np.uint8)
    if grid.unknown is not None:
        pixels[grid.unknown != 0] = PGM_UNKNOWN
    image_path = out.parent / name
    image_path.parent.mkdir(parents=True, exist_ok=True)
    write_pgm(image_path, np.ascontiguousarray(np.flipud(pixels)), comment="written by corridor")
    text = (
        f"image: {name}\n"
        "mode: trinary\n"
        f"resolution: {grid.resolution!r}\n"
        f"origin: [{grid.origin_x!r}, {grid.origin_y!r}, {grid.origin_yaw!r}]\n"
        "negate: 0\n"
        f"occupied_thresh: {SAVE_OCCUPIED_THRESH}\n"
        f"free_thresh: {SAVE_FREE_THRESH}\n"
    )
    out.write_text(text, encoding="utf-8")
    return out


# -- MovingAI ------------------------------------------------------------------------------------------

MOVINGAI_BLOCKED = frozenset("@TOW")
MOVINGAI_FREE = frozenset(".GSE")


def load_movingai_map(path: str | Path, resolution: float = 1.0) -> GridMap:
    """Load a MovingAI ``.map`` grid (``type``/``height``/``width``/``map`` header): '@', 'T', 'O', 'W'
    are obstacles, '.', 'G', 'S', 'E' free. The file's first line is the top (highest y) row."""
    src = Path(path)
    try:
        lines = src.read_text(encoding="ascii").splitlines()
    except FileNotFoundError:
        raise MapLoadError("path", str(src), "MovingAI map file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise MapLoadError("path", str(src), f"cannot read MovingAI map: {exc}") from None
    header: dict[str, str] = {}
    index = 0
    while index < len(lines):
        line = lines[index].strip()
        index += 1
        if not line:
            continue
        if line.lower() == "map":
            break
        key, _, value = line.partition(" ")
        header[key.lower()] = value.strip()
    else:
        raise MapLoadError("map", str(src), "MovingAI header has no 'map' line")
    dims = []
    for key in ("height", "width"):
        try:
            dims.append(int(header[key]))
        except (KeyError, ValueError):
            raise MapLoadError(key, header.get(key), "MovingAI header needs a positive integer") from None
        if dims[-1] <= 0:
            raise MapLoadError(key, dims[-1], "must be > 0")
    height, width = dims
    body = [line.rstrip() for line in lines[index:]]
    while body and not body[-1]:
        body.pop()
    if len(body) != height or any(len(row) != width for row in body):
        raise MapLoadError("map", str(src), f"expected {height} rows of {width} characters")
    chars = np.frombuffer("".join(body).encode("ascii"), dtype=np.uint8).reshape(height, width)
    blocked = np.isin(chars, np.frombuffer("".join(sorted(MOVINGAI_BLOCKED)).encode(), dtype=np.uint8))
    free = np.isin(chars, np.frombuffer("".join(sorted(MOVINGAI_FREE)).encode(), dtype=np.uint8))
    if not np.all(blocked | free):
        bad = sorted({chr(c) for c in chars[~(blocked | free)].ravel()})
        raise MapLoadError("map", "".join(bad), "unknown MovingAI terrain characters")
    if not (math.isfinite(resolution) and resolution > 0):
        raise MapLoadError("resolution", resolution, "must be > 0")
    return GridMap(
        occupied=np.ascontiguousarray(np.flipud(blocked), dtype=np.uint8),
        resolution=float(resolution),
        source=str(src.resolve()),
    )
