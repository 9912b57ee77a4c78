"""Triangle meshes (STL, binary or ASCII) and their plane sections, as articular points.

A cartilage or bone mesh cut by an axis plane (``"z=0.02"``: the sagittal plane 20 mm lateral of
the frame's origin, in the mesh's own frame and unit) gives segments; the articular edge on a side
(``superior``: the largest y at each x; ``inferior``: the smallest; ``anterior`` / ``posterior``:
the largest / smallest x at each y) is that envelope sampled on an even grid, the points
``kneedyn fit-profile`` and a preset's ``points = "..."`` profile read.

The axes are the OpenSim body frames': x anterior, y superior, z lateral for a right knee. Mesh
coordinates are taken in metres unless ``unit`` says otherwise.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import InputError

AXES = {"x": 0, "y": 1, "z": 2}
#: side -> (the axis whose extreme is taken, +1 for the largest / -1 for the smallest)
SIDES = {"superior": (1, 1), "inferior": (1, -1), "anterior": (0, 1), "posterior": (0, -1)}
UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3}


@dataclass(frozen=True)
class Plane:
    """The plane ``coordinate[axis] = offset`` [m]."""

    axis: int
    offset: float

    @property
    def in_plane(self) -> tuple[int, int]:
        """The two axes that span the plane, in x, y, z order."""
        a, b = (k for k in range(3) if k != self.axis)
        return a, b

    @classmethod
    def parse(cls, spec: str, field: str = "plane") -> "Plane":
        """``"z=0.02"`` (or ``"x = -0.01"``, ``"y=0"``): an axis plane, the offset in metres."""
        m = re.fullmatch(r"\s*([xyzXYZ])\s*=\s*([-+0-9.eE]+)\s*", spec or "")
        if m is None:
            raise InputError(field, f"give the plane as axis=offset in metres, e.g. \"z=0.02\", got {spec!r}.")
        try:
            offset = float(m.group(2))
        except ValueError:
            raise InputError(field, f"the plane's offset {m.group(2)!r} is not a number of metres.") from None
        if not math.isfinite(offset):
            raise InputError(field, f"the plane's offset must be finite, got {offset}.")
        return cls(AXES[m.group(1).lower()], offset)

    def __str__(self) -> str:
        return f"{'xyz'[self.axis]}={self.offset:g}"


def read_stl(path: str | Path, unit: str = "m") -> np.ndarray:
    """The triangles of an STL file, binary or ASCII, as an (n, 3, 3) array in metres."""
    path = Path(path)
    if unit not in UNITS:
        raise InputError("unit", f"the mesh unit must be one of {', '.join(UNITS)}, got {unit!r}.")
    if path.is_dir():
        raise InputError(str(path), "this is a directory; give an STL mesh file.")
    if not path.is_file():
        raise InputError(str(path), "the mesh file does not exist.")
    data = path.read_bytes()
    tri = _binary_stl(data)
    if tri is None:
        tri = _ascii_stl(data, path)
    if tri.shape[0] == 0:
        raise InputError(str(path), "the mesh holds no triangles.")
    if not np.all(np.isfinite(tri)):
        raise InputError(str(path), "the mesh has a vertex that is not a finite number.")
    return tri * UNITS[unit]


def _binary_stl(data: bytes) -> np.ndarray | None:
    """The triangles of a binary STL, or None when ``data`` is not one (its size must match its
    triangle count exactly: 84 + 50 n bytes)."""
    if len(data) < 84:
        return None
    n = int(np.frombuffer(data, dtype="<u4", count=1, offset=80)[0])
    if len(data) != 84 + 50 * n:
        return None
    rec = np.dtype([("normal", "<f4", (3,)), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    return np.frombuffer(data, dtype=rec, count=n, offset=84)["v"].astype(np.float64)


_VERTEX = re.compile(rb"vertex\s+(\S+)\s+(\S+)\s+(\S+)")


def _ascii_stl(data: bytes, path: Path) -> np.ndarray:
    head = data[:512].lstrip().lower()
    if not head.startswith(b"solid"):
        raise InputError(str(path), "not an STL mesh: neither a binary STL (84 + 50 n bytes) nor ASCII text starting with 'solid'.")
    try:
        v = np.array(_VERTEX.findall(data), dtype=np.float64)
    except ValueError:
        raise InputError(str(path), "an ASCII STL vertex holds something that is not a number.") from None
    if v.size == 0 or v.shape[0] % 3:
        raise InputError(str(path), f"the ASCII STL has {v.shape[0]} vertices, not three per facet.")
    return v.reshape(-1, 3, 3)


def section_segments(tri: np.ndarray, plane: Plane) -> np.ndarray:
    """The segments where the plane cuts the triangles: (m, 2, 2) in the plane's two axes [m].

    A triangle with one vertex exactly on the plane is nudged by 1e-12 m of the offset, so every
    cut crosses two edges."""
    a, b = plane.in_plane
    d = tri[:, :, plane.axis] - plane.offset
    d = np.where(d == 0.0, 1e-12, d)
    pos = d > 0.0
    cut = pos.any(axis=1) & ~pos.all(axis=1)
    t, dc = tri[cut], d[cut]
    ends = []
    for i, j in ((0, 1), (1, 2), (2, 0)):
        crosses = (dc[:, i] > 0.0) != (dc[:, j] > 0.0)
        s = np.where(crosses, dc[:, i] / np.where(crosses, dc[:, i] - dc[:, j], 1.0), np.nan)
        p = t[:, i] + s[:, None] * (t[:, j] - t[:, i])
        ends.append((crosses, p[:, (a, b)]))
    segs = np.empty((t.shape[0], 2, 2))
    count = np.zeros(t.shape[0], dtype=np.int64)
    for crosses, p in ends:
        segs[crosses & (count == 0), 0] = p[crosses & (count == 0)]
        second = crosses & (count == 1)
        segs[second, 1] = p[second]
        count += crosses
    return segs


@dataclass(frozen=True)
class Section:
    """The articular edge of a mesh section: ``u`` (the abscissa) and ``v`` (the edge) [m]."""

    u: np.ndarray
    v: np.ndarray
    plane: Plane
    side: str
    columns: tuple[str, str]  #: the mesh axes u and v are, e.g. ("x", "y")
    n_segments: int

    def write_csv(self, path: str | Path) -> Path:
        """``x_m,y_m`` rows (the axis names of the plane), atomically; ``kneedyn fit-profile`` reads it."""
        from .atomic import write_text

        lines = [f"# section of a mesh by the plane {self.plane}, {self.side} edge, {self.u.size} points, metres",
                 f"{self.columns[0]}_m,{self.columns[1]}_m"]
        lines += [f"{x:.9g},{y:.9g}" for x, y in zip(self.u, self.v)]
        return write_text(path, "\n".join(lines) + "\n")


def articular_edge(tri: np.ndarray, plane: Plane, side: str = "superior", points: int = 60,
                   trim: float = 0.0, where: str = "mesh", max_slope_deg: float | None = None) -> Section:
    """The ``side`` envelope of the mesh's section by ``plane``, sampled at ``points`` even
    abscissae strictly inside the section's extent (``trim`` [m] further in at each end).

    For ``superior`` the abscissa is the plane's x (or the first in-plane axis) and the edge the
    largest y at each abscissa; ``anterior`` takes the largest x at each y. ``max_slope_deg``: keep
    only the contiguous run of points around the edge's flattest point where its slope stays within it
    (a cartilage plate's rim, where the surface turns away, is dropped)."""
    if side not in SIDES:
        raise InputError("side", f"the side must be one of {', '.join(SIDES)}, got {side!r}.")
    if points < 4:
        raise InputError("points", f"at least 4 points are needed for a fit, got {points}.")
    edge_axis, sign = SIDES[side]
    a, b = plane.in_plane
    if edge_axis not in (a, b):
        raise InputError("side", f"the {side} side is along {'xyz'[edge_axis]}, which the plane {plane} does not contain; "
                         "cut with a plane that holds it (a sagittal z= plane holds every side).")
    segs = section_segments(tri, plane)
    if segs.shape[0] == 0:
        lo, hi = tri[:, :, plane.axis].min(), tri[:, :, plane.axis].max()
        raise InputError("plane", f"the plane {plane} misses the {where}, which spans {'xyz'[plane.axis]} = "
                         f"{lo:.4g} to {hi:.4g} m.")
    iv = 0 if edge_axis == a else 1  # which of the segment's two columns is the edge
    iu = 1 - iv
    uu, vv = segs[:, :, iu], segs[:, :, iv]
    u_lo, u_hi = float(uu.min()) + trim, float(uu.max()) - trim
    if not u_hi > u_lo:
        raise InputError("trim", f"trimming {trim:g} m at each end leaves nothing of the section's "
                         f"{float(uu.max() - uu.min()):.4g} m.")
    eps = 1e-9 * max(1.0, u_hi - u_lo)
    grid = np.linspace(u_lo + eps, u_hi - eps, points)
    lo_u, hi_u = uu.min(axis=1), uu.max(axis=1)
    du = uu[:, 1] - uu[:, 0]
    edge = np.full(points, np.nan)
    for k, g in enumerate(grid):  # the vertical line at g against every segment
        hit = (lo_u <= g) & (g <= hi_u) & (du != 0.0)
        if not hit.any():
            continue
        s = (g - uu[hit, 0]) / du[hit]
        vals = vv[hit, 0] + s * (vv[hit, 1] - vv[hit, 0])
        edge[k] = vals.max() if sign > 0 else vals.min()
    keep = np.isfinite(edge)
    if keep.sum() < 4:
        raise InputError("plane", f"the plane {plane} cuts the {where} in too small a section for a profile "
                         f"({int(keep.sum())} points).")
    cols = ("xyz"[(a, b)[iu]], "xyz"[(a, b)[iv]])
    u, v = grid[keep], edge[keep]
    if max_slope_deg is not None:
        if not (0.0 < max_slope_deg < 90.0):
            raise InputError("max_slope", f"the largest slope must lie between 0 and 90 deg, got {max_slope_deg}.")
        flattest = float(u[np.argmin(np.abs(np.gradient(v, u)))])
        run = trim_by_slope(u, v, max_slope_deg, around=flattest)
        if run.size < 4:
            raise InputError("max_slope", f"fewer than 4 points of the edge stay within {max_slope_deg:g} deg of slope.")
        u, v = u[run], v[run]
    return Section(u, v, plane, side, cols, int(segs.shape[0]))


def trim_by_slope(u: np.ndarray, v: np.ndarray, max_deg: float, around: float) -> np.ndarray:
    """The indices of the contiguous run of samples around the abscissa ``around`` whose slope
    |dv/du| stays within ``max_deg`` [deg]."""
    slope = np.degrees(np.arctan(np.abs(np.gradient(v, u))))
    k0 = int(np.argmin(np.abs(u - around)))
    lo = k0
    while lo > 0 and slope[lo - 1] <= max_deg:
        lo -= 1
    hi = k0
    while hi < u.size - 1 and slope[hi + 1] <= max_deg:
        hi += 1
    return np.arange(lo, hi + 1)


def section_mesh(path: str | Path, plane: str | Plane, side: str = "superior", points: int = 60, trim: float = 0.0,
                 unit: str = "m", max_slope_deg: float | None = None) -> Section:
    """Read an STL and return the articular edge of its section (see :func:`articular_edge`)."""
    pl = plane if isinstance(plane, Plane) else Plane.parse(plane)
    return articular_edge(read_stl(path, unit), pl, side, points=points, trim=trim, where=str(path), max_slope_deg=max_slope_deg)
