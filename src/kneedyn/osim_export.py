"""The knee as an OpenSim 4 model, and kneedyn motions that play in it (``kneedyn[opensim]``).

Built with OpenSim's own Python API from the model's element tables (:class:`Elements`), so
every moving body and force element the assembly knows is exported, not only the paper's knee:

- the femur is OpenSim's ground; the femur frame (x anterior, y along the femoral axis) is
  ground's (x, y), z out of the plane;
- each moving body is an OpenSim ``Body`` (mass; inertia I_zz about its centre of mass, with
  I_xx = I_yy = I_zz, which a planar motion never uses but OpenSim's inertia checks accept)
  whose frame is kneedyn's body frame (origin at the centre of mass), on a ``PlanarJoint`` to
  ground. The joint's coordinates (rz, tx, ty) carry kneedyn's names: ``alpha`` (the rotation
  of the body frame [rad], 234.79 deg at the paper's start), ``x0`` and ``y0`` (its centre of
  mass [m] in the femur frame) for the tibia; each coordinate's default is the start pose;
- a ``blankevoort1991`` element is a ``Blankevoort1991Ligament`` (linear stiffness [N per unit
  strain], transition strain, damping coefficient [N s per unit strain], slack length); a
  ``quadratic`` element (the paper's law, F = K (L - l0)^2 for L > l0) an
  ``ExpressionBasedPointToPointForce`` with that expression in the distance ``d``;
- each articular profile is a thin extruded ribbon mesh (``.obj``, 2 cm wide in z) over its
  domain, written next to the model and attached to its body, so the OpenSim GUI draws it;
- gravity is the model's.

OpenSim cannot represent the rigid contact between two polynomial profiles (it has no curve-
on-curve constraint with sliding contact points). The exported model therefore has no
contact: with a motion (``motion=``), every coordinate is **prescribed** by a natural cubic
spline (``SimmSpline``) through kneedyn's motion, so the model plays it, and OpenSim's analyses (ligament
lengths and forces, body kinematics) follow the kneedyn run. OpenSim writes the splines' points
with 6 significant digits (its format for array properties: x0 to about 1e-6 m, alpha to 1e-5
rad); the ``.mot`` carries the motion at full precision. The external loads are not
exported (their effect is in the motion).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import atomic_path, write_text
from .errors import KneedynError
from .model.assembly import GROUND, Elements
from .model.ligaments import LigamentLaw

#: out-of-plane width [m] of the profile ribbons (display only)
RIBBON_WIDTH = 0.02
#: points along each profile ribbon
RIBBON_POINTS = 121


def _osim():
    from .extras import require

    return require("opensim")


def coordinate_names(el: Elements) -> list[tuple[str, str, str]]:
    """Per moving body, the names of its PlanarJoint's (rz, tx, ty): kneedyn's column names of
    (theta, x, y), e.g. ``("alpha", "x0", "y0")`` for the tibia."""
    return [(b.columns[2], b.columns[0], b.columns[1]) for b in el.bodies]


def profile_mesh_obj(profile, samples: int = RIBBON_POINTS, width: float = RIBBON_WIDTH,
                     frame: tuple[float, float, float] = (0.0, 0.0, 0.0)) -> str:
    """A Wavefront OBJ ribbon: the profile curve y = f(x) over its domain, extruded +-width/2 in z,
    placed by the profile's own ``frame`` (origin [m], angle [rad]) in its body's frame."""
    u = np.linspace(*profile.domain, samples)
    w = np.polynomial.polynomial.polyval(u, profile.coefficients)
    c, s = np.cos(frame[2]), np.sin(frame[2])
    x, y = frame[0] + c * u - s * w, frame[1] + s * u + c * w
    lines = ["# kneedyn articular profile ribbon (m)"]
    for xi, yi in zip(x, y):
        lines.append(f"v {xi:.9g} {yi:.9g} {-width / 2:.9g}")
        lines.append(f"v {xi:.9g} {yi:.9g} {width / 2:.9g}")
    for k in range(samples - 1):
        a, b, c, d = 2 * k + 1, 2 * k + 2, 2 * k + 3, 2 * k + 4  # OBJ indices start at 1
        lines.append(f"f {a} {c} {d} {b}")
    return "\n".join(lines) + "\n"


def mesh_file(prefix: str, profile_name: str) -> str:
    """The file name of a profile's mesh, beside the model."""
    return f"{prefix}{profile_name}_profile.obj"


def _expression_quadratic(k: float, l0: float) -> str:
    # Lepton: step(x) = 1 for x >= 0; the (d - l0)^2 factor is zero at the switch anyway
    return f"{k!r}*step(d-{l0!r})*(d-{l0!r})^2"


def build_model(el: Elements, name: str, mesh_dir: Path | None = None, mesh_prefix: str = "") -> Any:
    """The OpenSim ``Model`` of element tables ``el`` (see the module docstring). With
    ``mesh_dir``, the profile meshes are written there (atomically) and attached by file name
    (``mesh_prefix`` + profile name + ``.obj``), which OpenSim resolves next to the model file."""
    osim = _osim()
    m = osim.Model()
    m.setName(name)
    m.set_length_units("meters")
    m.set_force_units("N")
    m.setGravity(osim.Vec3(el.gravity[0], el.gravity[1], 0.0))
    bodies = []
    for b, names in zip(el.bodies, coordinate_names(el)):
        body = osim.Body(b.name, b.mass, osim.Vec3(0), osim.Inertia(b.inertia, b.inertia, b.inertia))
        m.addBody(body)
        joint = osim.PlanarJoint(f"{b.name}_planar", m.getGround(), osim.Vec3(0), osim.Vec3(0), body, osim.Vec3(0),
                                 osim.Vec3(0))
        for i, (cname, value) in enumerate(zip(names, (b.pose[2], b.pose[0], b.pose[1]))):
            c = joint.upd_coordinates(i)
            c.setName(cname)
            c.setDefaultValue(float(value))
            if i == 0:
                c.setRangeMin(-4 * math.pi)
                c.setRangeMax(4 * math.pi)
            else:
                c.setRangeMin(-1.0)
                c.setRangeMax(1.0)
        m.addJoint(joint)
        bodies.append(body)

    def frame(k: int):
        return m.getGround() if k == GROUND else bodies[k]

    for fe in el.forces:
        if fe.law == LigamentLaw.BLANKEVOORT1991:
            o = osim.Blankevoort1991Ligament()
            o.setName(fe.name)
            path = o.updGeometryPath()
            path.appendNewPathPoint(f"{fe.name}_a", frame(fe.body_a), osim.Vec3(*fe.point_a, 0.0))
            path.appendNewPathPoint(f"{fe.name}_b", frame(fe.body_b), osim.Vec3(*fe.point_b, 0.0))
            for p in fe.law.parameters:  # each declared parameter to the property it names (``Param.osim``)
                getattr(o, f"set_{p.osim}")(float(fe.params[p.slot]))
            o.set_slack_length(float(fe.slack_length))
        elif fe.law == LigamentLaw.QUADRATIC:
            o = osim.ExpressionBasedPointToPointForce()
            o.setName(fe.name)
            o.setBody1Name(_body_path(el, fe.body_a))
            o.setBody2Name(_body_path(el, fe.body_b))
            o.setPoint1(osim.Vec3(*fe.point_a, 0.0))
            o.setPoint2(osim.Vec3(*fe.point_b, 0.0))
            (k,) = (float(fe.params[p.slot]) for p in fe.law.parameters)
            o.setExpression(_expression_quadratic(k, float(fe.slack_length)))
        else:  # pragma: no cover - a new law must say how it exports
            raise KneedynError(f"force element {fe.name}: the law {fe.law.key} has no OpenSim counterpart yet.")
        m.addForce(o)
    if mesh_dir is not None:
        for p in el.profiles:
            fname = mesh_file(mesh_prefix, p.name)
            write_text(Path(mesh_dir) / fname, profile_mesh_obj(p.profile, frame=p.frame))
            mesh = osim.Mesh(fname)
            mesh.setName(f"{p.name}_profile")
            frame(p.body).attachGeometry(mesh)
    m.finalizeConnections()
    return m


def _body_path(el: Elements, k: int) -> str:
    return "ground" if k == GROUND else el.bodies[k].name


def motion_table(el: Elements, table, in_degrees: bool = True):
    """An OpenSim ``TimeSeriesTable`` of the coordinates of a kneedyn result table (whose angles
    are in degrees): columns named as :func:`coordinate_names`, rotations in degrees
    (``inDegrees=yes``) or radians."""
    osim = _osim()
    names = [n for triple in coordinate_names(el) for n in triple]
    t = np.asarray(table["time"], dtype=float)
    cols = []
    for b in el.bodies:
        ang = np.asarray(table[b.columns[2]], dtype=float)
        cols += [ang if in_degrees else np.radians(ang), np.asarray(table[b.columns[0]], float),
                 np.asarray(table[b.columns[1]], float)]
    data = np.column_stack(cols)
    ts = osim.TimeSeriesTable()
    ts.setColumnLabels(names)
    for k in range(t.size):
        ts.appendRow(float(t[k]), osim.RowVector.createFromMat(data[k]))
    ts.addTableMetaDataString("inDegrees", "yes" if in_degrees else "no")
    return ts


def prescribe(model, el: Elements, table) -> None:
    """Prescribe every coordinate of ``model`` by a cubic spline (OpenSim's ``SimmSpline``) through the result
    ``table`` (SI; the table's angles in degrees)."""
    osim = _osim()
    t = np.asarray(table["time"], dtype=float)
    for b, names in zip(el.bodies, coordinate_names(el)):
        values = (np.radians(np.asarray(table[b.columns[2]], float)), np.asarray(table[b.columns[0]], float),
                  np.asarray(table[b.columns[1]], float))
        for cname, v in zip(names, values):
            c = model.updCoordinateSet().get(cname)
            spline = osim.SimmSpline()
            for tk, vk in zip(t.tolist(), v.tolist()):
                spline.addPoint(tk, vk)
            c.setPrescribedFunction(spline)
            c.setDefaultIsPrescribed(True)


def export(el: Elements, name: str, out: Path, result=None, motion_out: Path | None = None) -> dict[str, Any]:
    """Write ``out`` (.osim) and its profile meshes beside it and, with ``result``, the motion
    ``motion_out`` (.mot; default: ``out`` with ``.mot``), all atomically. Returns what was written."""
    osim = _osim()
    out = Path(out)
    if out.suffix.lower() != ".osim":
        raise KneedynError(f"--out: the OpenSim model must end in .osim, got {out.name!r}.")
    level = osim.Logger.getLevelString()
    osim.Logger.setLevelString("error")  # the meshes are resolved next to the model file, which does not exist yet
    try:
        model = build_model(el, name, out.parent, mesh_prefix=f"{out.stem}_")
    finally:
        osim.Logger.setLevelString(level)
    written: dict[str, Any] = {"model": str(out), "meshes": [str(out.parent / mesh_file(f"{out.stem}_", p.name))
                                                             for p in el.profiles]}
    if result is not None:
        prescribe(model, el, result.table)
        motion_out = Path(motion_out) if motion_out is not None else out.with_suffix(".mot")
        ts = motion_table(el, result.table)
        ts.addTableMetaDataString("kneedyn", f"{result.metadata.get('version', '')} model {name}")
        with atomic_path(motion_out) as tmp:
            osim.STOFileAdapter.write(ts, str(tmp))
        written["motion"] = str(motion_out)
        written["rows"] = int(ts.getNumRows())
    with atomic_path(out) as tmp:
        if not model.printToXML(str(tmp)):
            raise KneedynError(f"{out}: OpenSim could not write the model.")
    return written
