"""``kneedyn import-opensim``: an OpenSim knee (.osim, read as XML) as a sagittal kneedyn model file.

What is read, for a right knee whose bodies are ``femur_distal_r`` (the femur's knee frame),
``tibia_proximal_r`` + ``tibia_r`` and ``patella_r`` (the lenhart2015 layout of OpenSim JAM; the
names are options):

- the tibia's and the patella's mass, mass centre and inertia about z;
- every ``Blankevoort1991Ligament``: its path points, ``linear_stiffness``, ``slack_length``,
  ``transition_strain`` and ``damping_coefficient`` (the class defaults 0.06 and 0.003 N s when
  the file leaves them out);
- the muscles whose last path point lies on the patella: one quadriceps line;
- the cartilage meshes' elastic foundation (``elastic_modulus``, ``poissons_ratio``,
  ``thickness``) and the meshes themselves, sectioned by :mod:`kneedyn.mesh`.

Frames. OpenSim's knee frames have x anterior, y superior, z lateral (right knee) and coincide at
the default pose, all knee coordinates 0, which is the ligaments' reference pose. The kneedyn femur
frame is ``femur_distal_r`` seen in its x-y plane with y reversed (kneedyn's femur y points
distally): x = X, y = -Y. The tibia frame's origin is the tibia's mass centre C, x' = -(X - C_X),
y' = Y - C_Y (kneedyn's tibial x' points posteriorly, y' toward the knee), which is the femur frame
at alpha = 180 deg (full extension). The patella frame's origin is its mass centre, x'' = -Y
(distal), y'' = -X (posterior, toward its articular surface), which is theta_p = 90 deg at the
default pose. The trochlea's frame has its origin at the femur's, angle -90 deg: u = Y, w = X.

The third dimension is dropped: every point keeps its X and Y, the plane's z only chooses where the
meshes are cut. docs/opensim.md lists what cannot be carried into 2-D.
"""

from __future__ import annotations

import json
import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError

#: the Blankevoort1991Ligament class defaults (OpenSim 4.x, Blankevoort1991Ligament.h)
DEFAULT_TRANSITION_STRAIN = 0.06
DEFAULT_DAMPING = 0.003  #: N s per unit strain
#: the same, by OpenSim's property names (a property the file leaves out takes its class default)
OSIM_DEFAULTS = {"transition_strain": DEFAULT_TRANSITION_STRAIN, "damping_coefficient": DEFAULT_DAMPING}

#: ligament groups by the bundle name's prefix (lenhart2015's names)
GROUPS = (("ACL", ("ACL",)), ("PCL", ("PCL",)), ("MCL", ("MCL",)), ("LCL", ("LCL",)), ("PT", ("PT",)))


#: each section is cut where its slope passes this [deg]: the rim of a cartilage plate, or where a
#: surface turns away from the profile's frame (y = f(x) cannot follow a vertical tangent)
SLOPE_LIMIT_DEG = {"femur": 75.0, "tibia": 30.0, "trochlea": 60.0, "patella": 45.0}


def group_of(name: str) -> str:
    stem = name.rstrip("0123456789")
    for group, prefixes in GROUPS:
        if any(stem.startswith(p) for p in prefixes):
            return group
    return "other"


@dataclass(frozen=True)
class Bodies:
    """Which .osim bodies play which part (lenhart2015's right knee by default)."""

    femur: str = "femur_distal_r"
    femur_shaft: str = "femur_r"
    tibia: str = "tibia_proximal_r"
    tibia_shaft: str = "tibia_r"
    patella: str = "patella_r"


@dataclass
class Bundle:
    name: str
    group: str
    ends: tuple[str, str]  #: the two bodies it joins: femur, tibia or patella
    points: list[tuple[str, np.ndarray]]  #: (frame, location [m] in that frame), in path order
    stiffness: float
    slack_length: float
    transition_strain: float
    damping: float
    defaults: tuple[str, ...]  #: the properties the file left at the class default
    wraps: tuple[str, ...]


@dataclass
class Muscle:
    name: str
    max_isometric_force: float
    points: list[tuple[str, np.ndarray]]


@dataclass
class OsimKnee:
    path: Path
    body_mass: dict[str, float]
    body_com: dict[str, np.ndarray]
    body_inertia: dict[str, np.ndarray]  #: Ixx Iyy Izz Ixy Ixz Iyz [kg m^2] about the mass centre
    frames: dict[str, np.ndarray]  #: each body's origin in the femur frame at the default pose [m]
    bundles: list[Bundle]
    muscles: list[Muscle]
    meshes: dict[str, dict]  #: contact meshes by body: file, modulus, poisson, thickness
    n_bodies: int
    joint_defaults: dict[str, float] = field(default_factory=dict)


def _floats(text: str | None, n: int, where: str) -> np.ndarray:
    try:
        v = np.array([float(t) for t in (text or "").split()])
    except ValueError:
        raise InputError(where, f"expected {n} numbers, got {text!r}.") from None
    if v.size != n:
        raise InputError(where, f"expected {n} numbers, got {text!r}.")
    return v


def _frame_name(socket: str | None) -> str:
    return (socket or "").rstrip("/").split("/")[-1]


def read_osim(path: str | Path, bodies: Bodies = Bodies()) -> OsimKnee:
    """The knee's parts of an .osim file, read as XML (no OpenSim needed)."""
    path = Path(path)
    if path.is_dir():
        raise InputError(str(path), "this is a directory; give the .osim model file.")
    if not path.is_file():
        raise InputError(str(path), "the .osim file does not exist.")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise InputError(str(path), f"not an .osim (XML) file: {exc}.") from None
    model = root.find("Model")
    if model is None:
        raise InputError(str(path), "the XML file holds no <Model>; it is not an OpenSim model.")
    mass, com, inertia = {}, {}, {}
    for b in model.iter("Body"):
        n = b.get("name")
        mass[n] = float(b.findtext("mass", "0"))
        com[n] = _floats(b.findtext("mass_center"), 3, f"BodySet.{n}.mass_center")
        inertia[n] = _floats(b.findtext("inertia"), 6, f"BodySet.{n}.inertia")
    for part in ("femur", "tibia", "tibia_shaft", "patella"):
        if getattr(bodies, part) not in mass:
            raise InputError(f"BodySet.{getattr(bodies, part)}", f"the model has no body {getattr(bodies, part)!r} (the {part}); "
                             "name it with the importer's body options.")
    frames = _default_frames(model, bodies, path)
    from .model.ligaments import LigamentLaw

    # OpenSim's property -> kneedyn's parameter, from the law's declaration (``Param.osim``)
    mapped = {p.osim: p.name for p in LigamentLaw.BLANKEVOORT1991.parameters if p.osim}
    bundles = []
    for lig in model.iter("Blankevoort1991Ligament"):
        name = lig.get("name")
        pts = _path_points(lig, f"ForceSet.{name}")
        ends = tuple(_part(f, bodies) for f, _ in (pts[0], pts[-1]))
        got = {k: lig.findtext(k) for k in (*mapped, "slack_length")}
        for k, v in got.items():
            if v is None and k not in OSIM_DEFAULTS:
                raise InputError(f"ForceSet.{name}.{k}", "this Blankevoort1991Ligament property is missing.")
        wraps = tuple(w.findtext("wrap_object") for w in lig.iter("PathWrap"))
        bundles.append(Bundle(
            name=name, group=group_of(name), ends=ends, points=pts,
            **{mapped.get(k, k): float(v or OSIM_DEFAULTS[k]) if k in OSIM_DEFAULTS else float(v) for k, v in got.items()},
            defaults=tuple(k for k in OSIM_DEFAULTS if got[k] is None), wraps=wraps))
    if not bundles:
        raise InputError(f"{path}: ForceSet", "the model has no Blankevoort1991Ligament; a kneedyn knee needs its ligaments.")
    muscles = []
    for tag in ("Millard2012EquilibriumMuscle", "Thelen2003Muscle", "DeGrooteFregly2016Muscle", "Millard2012AccelerationMuscle"):
        for m in model.iter(tag):
            muscles.append(Muscle(m.get("name"), float(m.findtext("max_isometric_force", "0")),
                                  _path_points(m, f"ForceSet.{m.get('name')}")))
    meshes = {}
    for cm in model.iter("Smith2018ContactMesh"):
        meshes[_frame_name(cm.findtext("socket_frame"))] = {
            "name": cm.get("name"), "file": cm.findtext("mesh_file"), "back_file": cm.findtext("mesh_back_file"),
            "modulus": float(cm.findtext("elastic_modulus", "nan")), "poisson": float(cm.findtext("poissons_ratio", "nan")),
            "thickness": float(cm.findtext("thickness", "nan")),
            "variable_thickness": (cm.findtext("use_variable_thickness") or "").strip() == "true"}
    formulation = {c.get("name"): c.findtext("elastic_foundation_formulation") for c in model.iter("Smith2018ArticularContactForce")}
    for m in meshes.values():
        m["formulations"] = formulation
    return OsimKnee(path, mass, com, inertia, frames, bundles, muscles, meshes, n_bodies=len(mass))


def _path_points(force: ET.Element, where: str) -> list[tuple[str, np.ndarray]]:
    pps = force.find("GeometryPath/PathPointSet/objects")
    pts = []
    for p in (pps if pps is not None else []):
        if p.tag not in ("PathPoint", "ConditionalPathPoint"):
            continue
        pts.append((_frame_name(p.findtext("socket_parent_frame")), _floats(p.findtext("location"), 3, f"{where}.{p.get('name')}")))
    if len(pts) < 2:
        raise InputError(where, "its path has fewer than two fixed path points.")
    return pts


def _part(frame: str, bodies: Bodies) -> str:
    if frame in (bodies.femur, bodies.femur_shaft):
        return "femur"
    if frame in (bodies.tibia, bodies.tibia_shaft):
        return "tibia"
    if frame == bodies.patella:
        return "patella"
    return frame


def _default_frames(model: ET.Element, bodies: Bodies, path: Path) -> dict[str, np.ndarray]:
    """Each body's origin in the femur frame at the default pose [m], from the joints' offset
    frames and default translations; a joint of the knee chain with a non-zero default rotation is
    refused (the projection assumes parallel frames there)."""
    joints = {}
    for j in model.iter():
        if j.tag not in ("CustomJoint", "WeldJoint", "PinJoint"):
            continue
        offs = {f.get("name"): (_frame_name(f.findtext("socket_parent")), _floats(f.findtext("translation"), 3, j.get("name")),
                                _floats(f.findtext("orientation"), 3, j.get("name"))) for f in j.iter("PhysicalOffsetFrame")}

        def resolve(sock, offs=offs):
            n = _frame_name(sock)
            if n in offs:
                body, t, r = offs[n]
                return body, t, r
            return n, np.zeros(3), np.zeros(3)

        parent, tp, rp = resolve(j.findtext("socket_parent_frame"))
        child, tc, rc = resolve(j.findtext("socket_child_frame"))
        trans, rot = np.zeros(3), 0.0
        coords = {c.get("name"): float(c.findtext("default_value", "0")) for c in j.iter("Coordinate")}
        for ta in j.iter("TransformAxis"):
            cname = (ta.findtext("coordinates") or "").strip()
            if cname in coords and (ta.find("LinearFunction") is not None):
                axis = _floats(ta.findtext("axis"), 3, j.get("name"))
                if ta.get("name", "").startswith("translation"):
                    trans = trans + coords[cname] * axis
                else:
                    rot = max(rot, abs(coords[cname]))
        joints[child] = (parent, tp - tc + trans, max(np.abs(rp).max(), np.abs(rc).max(), rot), coords)
    pos = {bodies.femur: np.zeros(3)}

    def place(body, depth=0):
        if body in pos:
            return pos[body]
        if body not in joints or depth > 20:
            raise InputError(f"{path}: JointSet", f"the body {body!r} is not joined to {bodies.femur!r} by the model's joints.")
        parent, t, rot, _ = joints[body]
        if rot > 1e-9:
            raise InputError(f"JointSet.{body}", "its joint has a non-zero default rotation; the importer needs the knee's "
                             "frames parallel at the default pose.")
        if parent in pos or parent in joints:
            pos[body] = place(parent, depth + 1) + t
        else:
            raise InputError(f"JointSet.{body}", f"its parent {parent!r} is not in the knee's chain.")
        return pos[body]

    # the femur shaft is the femur_distal frame's parent: invert that one weld
    if bodies.femur in joints and joints[bodies.femur][0] == bodies.femur_shaft:
        pos[bodies.femur_shaft] = -joints[bodies.femur][1]
        hip = next((b for b, j in joints.items() if b == bodies.femur_shaft), None)
        if hip is not None:  # the pelvis, at the default hip pose (rotations 0 in lenhart2015)
            parent, t, rot, _ = joints[hip]
            if rot < 1e-9:
                pos[parent] = pos[bodies.femur_shaft] - t
    for b in (bodies.tibia, bodies.tibia_shaft, bodies.patella):
        place(b)
    return pos


# --- geometry -----------------------------------------------------------------------------------

def in_femur(knee: OsimKnee, frame: str, loc: np.ndarray) -> np.ndarray:
    """A point [m] of ``frame`` in the femur frame at the default pose (3-D, OpenSim axes)."""
    if frame not in knee.frames:
        raise InputError(f"path point on {frame}", f"the frame {frame!r} is not placed at the default pose.")
    return knee.frames[frame] + loc


def to_femur2d(p: np.ndarray) -> tuple[float, float]:
    """OpenSim femur-frame point -> kneedyn femur (x, y) = (X, -Y)."""
    return float(p[0]), float(-p[1])


def to_tibia2d(p: np.ndarray, com: np.ndarray) -> tuple[float, float]:
    """OpenSim femur-frame point (the tibia at its default pose) -> kneedyn tibia (x', y')."""
    return float(-(p[0] - com[0])), float(p[1] - com[1])


def to_patella2d(p: np.ndarray, com: np.ndarray) -> tuple[float, float]:
    """OpenSim femur-frame point (the patella at its default pose) -> kneedyn patella (x'', y'')."""
    return float(-(p[1] - com[1])), float(-(p[0] - com[0]))


@dataclass(frozen=True)
class Projected:
    """One bundle in the plane: its kneedyn ends and the lengths that keep its reference strain."""

    name: str
    group: str
    ends: tuple[str, str]
    a: tuple[float, float]  #: the first end, in its body's kneedyn frame
    b: tuple[float, float]
    length_3d: float  #: the 3-D path length at the reference pose [m] (OpenSim's, wrapped, when given; else straight)
    length_straight: float  #: the straight path through every path point at the reference pose [m]
    length_2d: float  #: the projected distance between the kneedyn ends at the reference pose [m]
    strain_ref: float  #: length_3d / slack_length - 1
    slack_2d: float  #: length_2d / (1 + strain_ref)
    stiffness_2d: float  #: N per unit strain (scaled by slack_2d / slack when the path crosses more joints)
    note: str


def project_bundle(knee: OsimKnee, bd: Bundle, coms: dict[str, np.ndarray], path_length: float | None = None) -> Projected:
    """One bundle in the plane. ``path_length`` [m]: its 3-D length at the reference pose as OpenSim
    computes it (wrapping included, :func:`opensim_path_lengths`); without it the straight path
    through its path points."""
    pts3 = [in_femur(knee, f, p) for f, p in bd.points]
    straight = float(sum(np.linalg.norm(q - p) for p, q in zip(pts3, pts3[1:])))
    length_3d = straight if path_length is None else float(path_length)
    parts = [_part_of_frame(knee, f) for f, _ in bd.points]
    # the kneedyn ends: the path's points on either side of the knee (the last femoral / first
    # other), so that a path crossing the hip (the ITB) keeps its knee segment
    a_idx = max(i for i, p in enumerate(parts) if p == parts[0])
    b_idx = a_idx + 1
    ends = (parts[a_idx], parts[-1])
    pa, pb = pts3[a_idx], pts3[b_idx]
    length_2d = float(math.hypot(pa[0] - pb[0], pa[1] - pb[1]))
    strain = length_3d / bd.slack_length - 1.0
    slack_2d = length_2d / (1.0 + strain)
    fixed = length_3d - float(np.linalg.norm(pb - pa))
    k = bd.stiffness
    notes = []
    if len(pts3) > 2:
        notes.append(f"{len(pts3)} path points: the segment across the knee carried ({fixed * 1e3:.1f} mm of path fixed to one body)")
        k = bd.stiffness * slack_2d / bd.slack_length  # the force per metre of lengthening kept
    if bd.wraps:
        notes.append(f"wraps over {', '.join(bd.wraps)} in OpenSim: not carried in 2-D, "
                     + ("the strain from OpenSim's wrapped path" if path_length is not None else "the strain from the straight path"))

    def local(part, p):
        if part == "femur":
            return to_femur2d(p)
        if part == "tibia":
            return to_tibia2d(p, coms["tibia"])
        return to_patella2d(p, coms["patella"])

    return Projected(bd.name, bd.group, ends, local(ends[0], pa), local(ends[1], pb), length_3d, straight, length_2d, strain,
                     slack_2d, k, "; ".join(notes))


def read_path_lengths(path: str | Path) -> dict[str, float]:
    """``name,length_m`` rows (a header line allowed): each bundle's 3-D path length [m]."""
    path = Path(path)
    if not path.is_file():
        raise InputError(str(path), "the path-length file does not exist.")
    out = {}
    for lineno, line in enumerate(path.read_text().splitlines(), start=1):
        text = line.strip()
        if not text or text.startswith("#"):
            continue
        parts = [t.strip() for t in text.split(",")]
        try:
            value = float(parts[1]) if len(parts) == 2 else math.nan
        except ValueError:
            if not out:
                continue  # the header
            raise InputError(f"{path}:{lineno}", "every row after the header must be name,length_m.") from None
        if not (math.isfinite(value) and value > 0.0):
            raise InputError(f"{path}:{lineno}", "every row must be name,length_m with a positive length in metres.")
        out[parts[0]] = value
    if not out:
        raise InputError(str(path), "the file holds no name,length_m rows.")
    return out


def write_path_lengths(path: str | Path, lengths: dict[str, float]) -> Path:
    """``name,length_m`` rows, atomically (:func:`read_path_lengths` reads them)."""
    from .atomic import write_text

    return write_text(path, "name,length_m\n" + "".join(f"{k},{v:.12g}\n" for k, v in lengths.items()))


def opensim_path_lengths(osim: str | Path) -> dict[str, float]:
    """Every Blankevoort1991Ligament's length [m] at the default pose, computed by OpenSim (the
    ``opensim`` extra) with its wrapping. The JAM plugin components (``Smith2018*``, the contact
    mesh set) and the mesh geometry are removed first, so that a plain OpenSim loads the rest."""
    import tempfile

    from .extras import require

    osim_mod = require("opensim")
    root = ET.parse(osim).getroot()
    for parent in root.iter():
        for child in list(parent):
            if child.tag.startswith("Smith2018") or child.tag in ("ContactGeometrySet", "Mesh"):
                parent.remove(child)
    with tempfile.TemporaryDirectory() as tmp:
        stripped = Path(tmp) / "stripped.osim"
        ET.ElementTree(root).write(stripped)
        model = osim_mod.Model(str(stripped))
        state = model.initSystem()
        out = {}
        forces = model.getForceSet()
        for i in range(forces.getSize()):
            f = forces.get(i)
            if f.getConcreteClassName() == "Blankevoort1991Ligament":
                out[f.getName()] = float(osim_mod.Blankevoort1991Ligament.safeDownCast(f).getLength(state))
    return out


def _part_of_frame(knee: OsimKnee, frame: str) -> str:
    b = Bodies()
    part = _part(frame, b)
    return "femur" if part not in ("femur", "tibia", "patella") else part


# --- the model file ------------------------------------------------------------------------------

def _q(value, unit: str | None, status: str, source: str) -> str:
    if isinstance(value, (list, tuple)):
        v = "[" + ", ".join(_num(x) for x in value) + "]"
    elif isinstance(value, str):
        v = json.dumps(value)
    else:
        v = _num(value)
    parts = [f"value = {v}"]
    if unit is not None:
        parts.append(f"unit = {json.dumps(unit)}")
    parts += [f"status = {json.dumps(status)}", f"source = {json.dumps(source)}"]
    return "{ " + ", ".join(parts) + " }"


def _num(x: float) -> str:
    s = f"{float(x):.10g}"
    return s if any(c in s for c in ".en") else s + ".0"


@dataclass
class ProfileOut:
    name: str
    coefficients: tuple[float, ...]
    domain: tuple[float, float]
    degree: int
    residual_sd: float
    n_points: int
    x: np.ndarray
    y: np.ndarray
    source: str


def _fit(name: str, x: np.ndarray, y: np.ndarray, source: str, max_degree: int = 8) -> ProfileOut:
    from .fit import fit_profile

    order = np.argsort(x)
    x, y = x[order], y[order]
    f = fit_profile(x, y, max_degree=max_degree, where=name)
    return ProfileOut(name, f.coefficients, (float(x.min()), float(x.max())), f.degree, f.residual_sd[f.degree], x.size, x, y,
                      source)


def _offset(u: np.ndarray, v: np.ndarray, h: float, sign: float) -> tuple[np.ndarray, np.ndarray]:
    """The curve v(u) moved by h along its normal, toward +v (sign +1) or -v (sign -1)."""
    d = np.gradient(v, u)
    n = np.hypot(1.0, d)
    return u - sign * h * d / n, v + sign * h / n


@dataclass
class ImportResult:
    toml: str
    report: dict
    profiles: list[ProfileOut]
    projected: list[Projected]


def import_opensim(osim: str | Path, *, plane: str = "sagittal", compartment_z: float = -0.020, patella_z: float = 0.0,
                   trochlea_z: float | None = None, geometry: str | Path | None = None, femoral_cartilage: float | None = None,
                   tibiofemoral_contact: str = "elastic-foundation-log", name: str | None = None,
                   points_dir: str | Path | None = None, femur_margin: float = 0.004,
                   path_lengths: dict[str, float] | None = None,
                   bodies: Bodies = Bodies()) -> ImportResult:
    """The kneedyn model file (TOML text) of an OpenSim knee, and a report of what was carried.

    ``compartment_z`` [m]: the sagittal plane of the tibiofemoral profiles, in the femur frame
    (lenhart2015: -0.020, the medial compartment); ``patella_z`` [m]: the patellar cartilage's
    section plane in the patella frame; ``trochlea_z`` [m]: the trochlea's, in the femur frame
    (default: the patella's origin at the default pose plus ``patella_z``). ``geometry``: the mesh
    directory (default ``Geometry`` beside the .osim). ``femoral_cartilage`` [m]: the thickness laid
    on the femoral subchondral bone where the femoral cartilage mesh is missing (default: the
    file's nominal cartilage thickness). ``tibiofemoral_contact``: ``elastic-foundation-log`` (the
    file's nonlinear elastic foundation), ``elastic-foundation`` (linear) or ``rigid``.
    ``path_lengths``: each bundle's 3-D length [m] at the reference pose as OpenSim computes it
    (wrapping included; :func:`opensim_path_lengths`, :func:`read_path_lengths`); without them the
    reference strains come from the straight paths through the path points.
    ``femur_margin`` [m]: how far anterior of the tibial cartilage's anterior edge the femoral
    condylar profile reaches.
    """
    from .mesh import Plane, articular_edge, read_stl, trim_by_slope

    if plane != "sagittal":
        raise InputError("--plane", f"only the sagittal plane is supported, got {plane!r}.")
    laws = ("elastic-foundation-log", "elastic-foundation", "rigid")
    if tibiofemoral_contact not in laws:
        raise InputError("--tibiofemoral-contact", f"give one of {', '.join(laws)}, got {tibiofemoral_contact!r}.")
    osim = Path(osim)
    knee = read_osim(osim, bodies)
    geo = Path(geometry) if geometry is not None else osim.parent / "Geometry"
    src = osim.name

    # bodies: the tibia is tibia_proximal_r + tibia_r (welded), the patella patella_r
    t_parts = [(bodies.tibia, knee.body_mass[bodies.tibia]), (bodies.tibia_shaft, knee.body_mass[bodies.tibia_shaft])]
    m_t = sum(m for _, m in t_parts)
    coms3 = {b: in_femur(knee, b, knee.body_com[b]) for b, _ in t_parts}
    com_t = sum(m * coms3[b] for b, m in t_parts) / m_t
    izz_t = sum(knee.body_inertia[b][2] + m * float((coms3[b][0] - com_t[0]) ** 2 + (coms3[b][1] - com_t[1]) ** 2)
                for b, m in t_parts)
    m_p = knee.body_mass[bodies.patella]
    com_p = in_femur(knee, bodies.patella, knee.body_com[bodies.patella])
    izz_p = float(knee.body_inertia[bodies.patella][2])
    coms = {"tibia": com_t, "patella": com_p}

    # ligaments
    if path_lengths is not None:
        missing = [b.name for b in knee.bundles if b.name not in path_lengths]
        if missing:
            raise InputError("--path-lengths", f"no path length for {', '.join(missing[:5])}"
                             f"{' ...' if len(missing) > 5 else ''}; give one row per Blankevoort1991Ligament.")
    proj = [project_bundle(knee, b, coms, None if path_lengths is None else path_lengths[b.name]) for b in knee.bundles]
    tf = [p for p in proj if set(p.ends) == {"femur", "tibia"}]
    pt = [p for p in proj if set(p.ends) == {"patella", "tibia"}]
    dropped = [p for p in proj if p not in tf and p not in pt]
    if not tf:
        raise InputError(f"{osim}: ForceSet", "no Blankevoort1991Ligament joins the femur and the tibia.")
    if not pt:
        raise InputError(f"{osim}: ForceSet", "no Blankevoort1991Ligament joins the patella and the tibia (the patellar tendon).")

    # quadriceps: the muscles whose path ends on the patella
    quads = [m for m in knee.muscles if m.points[-1][0] == bodies.patella]
    if not quads:
        raise InputError(f"{osim}: ForceSet", "no muscle inserts on the patella; the quadriceps line needs one.")
    f_tot = sum(m.max_isometric_force for m in quads)
    ins = sum(m.max_isometric_force * in_femur(knee, *m.points[-1]) for m in quads) / f_tot
    dirs = []
    for m in quads:
        p_ins = in_femur(knee, *m.points[-1])
        p_prev = in_femur(knee, *m.points[-2])
        d = np.array([p_prev[0] - p_ins[0], p_prev[1] - p_ins[1]])
        dirs.append(m.max_isometric_force * d / np.linalg.norm(d))
    qdir = sum(dirs) / np.linalg.norm(sum(dirs))
    q_femur3 = ins[:2] + 0.2 * qdir
    upper = {bodies.femur, bodies.femur_shaft, "pelvis"}
    lower = {bodies.tibia, bodies.tibia_shaft, "talus_r", "calcn_r", "toes_r"}
    hams = [m for m in knee.muscles if m not in quads and {f for f, _ in m.points} & upper and {f for f, _ in m.points} & lower]

    # profiles from the meshes
    meshes = knee.meshes
    tib_mesh = meshes.get(bodies.tibia, {})
    pat_mesh = meshes.get(bodies.patella, {})
    fem_mesh = meshes.get(bodies.femur, {})
    h_nom = float(fem_mesh.get("thickness", tib_mesh.get("thickness", 0.003)))
    h_fem = h_nom if femoral_cartilage is None else float(femoral_cartilage)

    def mesh_file(entry: dict, fallback: str, what: str) -> Path:
        for cand in (entry.get("file"), fallback):
            if cand and (geo / cand).is_file():
                return geo / cand
        raise InputError(f"{what} mesh", f"neither {entry.get('file')!r} nor {fallback!r} is in {geo}.")

    stem = re.sub(r"-tibia-cartilage\.stl$", "", tib_mesh.get("file", "lenhart2015-R-tibia-cartilage.stl"))
    tib_file = mesh_file(tib_mesh, f"{stem}-tibia-cartilage.stl", "tibial cartilage")
    pat_file = mesh_file(pat_mesh, f"{stem}-patella-cartilage.stl", "patellar cartilage")
    fem_cart = geo / fem_mesh.get("file", "") if fem_mesh.get("file") else None
    femur_reconstructed = not (fem_cart is not None and fem_cart.is_file())
    fem_file = mesh_file({}, f"{stem}-femur-subchondral-bone.stl", "femoral subchondral bone") if femur_reconstructed else fem_cart
    h_lay = h_fem if femur_reconstructed else 0.0

    def rel(p: Path) -> str:
        return p.name

    fem_tri, tib_tri, pat_tri = read_stl(fem_file), read_stl(tib_file), read_stl(pat_file)
    # femur (tibiofemoral): the inferior edge at the compartment's plane
    fs = articular_edge(fem_tri, Plane(2, compartment_z), "inferior", points=120, where=str(fem_file))
    fu, fv = _offset(fs.u, fs.v, h_lay, -1.0)  # cartilage laid below (distal of) the bone
    keep = trim_by_slope(fu, fv, SLOPE_LIMIT_DEG['femur'], around=float(fu[np.argmin(fv)]))
    # anterior of the tibial cartilage's rim (plus a margin) the condyle turns into the trochlea,
    # which the patella meets, not the tibia
    ts = articular_edge(tib_tri, Plane(2, compartment_z), "superior", points=80, where=str(tib_file))
    keep_t = trim_by_slope(ts.u, ts.v, SLOPE_LIMIT_DEG['tibia'], around=float(np.median(ts.u)))
    x_front = float(ts.u[keep_t].max()) + femur_margin
    keep = keep[fu[keep] <= x_front]
    fem_x, fem_y = fu[keep], -fv[keep]
    fem_note = (f"femoral subchondral bone {rel(fem_file)} cut at z = {compartment_z:g} m (inferior edge), "
                f"{h_lay * 1e3:g} mm of cartilage laid along its normal (the femoral cartilage mesh is missing), ")
    if not femur_reconstructed:
        fem_note = f"femoral cartilage {rel(fem_file)} cut at z = {compartment_z:g} m (inferior edge), "
    fem = _fit("femur_profile", fem_x, fem_y, fem_note + f"kneedyn x = X, y = -Y; trimmed where the slope passes {SLOPE_LIMIT_DEG['femur']:g} deg and "
               f"{femur_margin * 1e3:g} mm anterior of the tibial cartilage's anterior edge (X = {x_front:.4g} m), where the "
               "condyle turns into the trochlea")
    # tibia: the superior edge of its cartilage
    keep = keep_t
    tx, ty = -(ts.u[keep] - com_t[0]), ts.v[keep] - com_t[1]
    tib = _fit("tibia_profile", tx, ty, f"tibial cartilage {rel(tib_file)} cut at z = {compartment_z:g} m (superior edge), "
               f"x' = -(X - C_X), y' = Y - C_Y; trimmed at the rim where the slope passes {SLOPE_LIMIT_DEG['tibia']:g} deg")
    # trochlea: the anterior edge of the femur at the patella's plane, u = Y, w = X (+ cartilage)
    z_tr = float(com_p[2] + patella_z) if trochlea_z is None else float(trochlea_z)
    trs = articular_edge(fem_tri, Plane(2, z_tr), "anterior", points=100, where=str(fem_file))
    tu, tw = _offset(trs.u, trs.v, h_lay, +1.0)
    keep = trim_by_slope(tu, tw, SLOPE_LIMIT_DEG['trochlea'], around=float(tu[np.argmax(tw)]))
    tro = _fit("patella.trochlea", tu[keep], tw[keep],
               f"femur {rel(fem_file)} cut at z = {z_tr:g} m (anterior edge) with {h_lay * 1e3:g} mm of cartilage laid on it; "
               f"u = Y, w = X in the trochlea frame; trimmed where the slope passes {SLOPE_LIMIT_DEG['trochlea']:g} deg")
    # patella: the posterior edge of its cartilage, x'' = -Y, y'' = -X
    ps = articular_edge(pat_tri, Plane(2, patella_z), "posterior", points=80, where=str(pat_file))
    keep = trim_by_slope(ps.u, ps.v, SLOPE_LIMIT_DEG['patella'], around=float(ps.u[np.argmin(ps.v)]))
    px, py = -(ps.u[keep]), -(ps.v[keep])  # the cartilage is in the patella frame: its origin is the mass centre
    pat = _fit("patella.profile", px, py, f"patellar cartilage {rel(pat_file)} cut at z = {patella_z:g} m of its frame "
               f"(posterior edge), x'' = -Y, y'' = -X; trimmed where the slope passes {SLOPE_LIMIT_DEG['patella']:g} deg")

    # the starting contacts: where the profiles, at the default pose, come nearest (parallel tangents)
    P = np.polynomial.Polynomial
    fpol, tpol = P(fem.coefficients), P(tib.coefficients)
    xs = np.linspace(max(fem.domain[0], -tib.domain[1] + com_t[0]), min(fem.domain[1], -tib.domain[0] + com_t[0]), 2001)
    tib_y_in_femur = -(tpol(-(xs - com_t[0])) + com_t[1])  # the tibial surface in kneedyn femur y at the default pose
    gap_tf = tib_y_in_femur - fpol(xs)  # > 0: apart
    k = int(np.argmin(gap_tf))
    start_fx, start_tx = float(xs[k]), float(-(xs[k] - com_t[0]))
    gpol, ppol = P(tro.coefficients), P(pat.coefficients)
    us = np.linspace(max(tro.domain[0], -pat.domain[1] + com_p[1]), min(tro.domain[1], -pat.domain[0] + com_p[1]), 2001)
    pat_w = -ppol(-(us - com_p[1])) + com_p[0]  # the patellar surface's X at each Y, default pose
    gap_pf = pat_w - gpol(us)
    k = int(np.argmin(gap_pf))
    start_u, start_px = float(us[k]), float(-(us[k] - com_p[1]))

    # the contact layers
    E = float(tib_mesh.get("modulus", 5e6))
    nu = float(tib_mesh.get("poisson", 0.45))
    h_pair = h_nom * 2.0
    widths = {}
    for key, tri in (("tibiofemoral", tib_tri), ("patellofemoral", pat_tri)):
        zs = np.arange(tri[:, :, 2].min(), tri[:, :, 2].max(), 0.001)
        from .mesh import section_segments

        widths[key] = 0.001 * sum(1 for z in zs if section_segments(tri, Plane(2, float(z))).shape[0] > 0)
    form = next(iter(tib_mesh.get("formulations", {}).values()), "nonlinear") if tib_mesh else "nonlinear"
    pf_law = "elastic-foundation-log" if form == "nonlinear" else "elastic-foundation"

    report = {
        "osim": str(osim), "path_lengths": "opensim" if path_lengths is not None else "straight", "n_bodies": knee.n_bodies, "tibia_com_m": [float(com_t[0]), float(com_t[1])],
        "patella_com_m": [float(com_p[0]), float(com_p[1])], "n_bundles": len(knee.bundles),
        "n_bundles_carried": len(tf) + len(pt), "n_tibiofemoral": len(tf), "n_patellar_tendon": len(pt),
        "dropped": [p.name for p in dropped], "n_muscles": len(knee.muscles), "quadriceps": {m.name: m.max_isometric_force for m in quads},
        "quadriceps_max_isometric_force": f_tot,
        "tibial_lines": {m.name: m.max_isometric_force for m in hams},
        "groups": {}, "profiles": {}, "femur_reconstructed": femur_reconstructed, "femoral_cartilage_m": h_lay,
        "start": {"femur_x": start_fx, "tibia_x": start_tx, "tf_gap_m": float(gap_tf.min()), "trochlea_u": start_u,
                  "patella_x": start_px, "pf_gap_m": float(gap_pf.min())},
        "contact": {"modulus": E, "poisson": nu, "thickness_pair": h_pair, "widths": widths, "tibiofemoral": tibiofemoral_contact,
                    "patellofemoral": pf_law},
    }
    for p in proj:
        g = report["groups"].setdefault(p.group if p in tf or p in pt else f"{p.group} (not carried)",
                                        {"n": 0, "length_3d_mm": [], "length_straight_mm": [], "length_2d_mm": [],
                                         "strain_ref": []})
        g["n"] += 1
        g["length_3d_mm"].append(p.length_3d * 1e3)
        g["length_straight_mm"].append(p.length_straight * 1e3)
        g["length_2d_mm"].append(p.length_2d * 1e3)
        g["strain_ref"].append(p.strain_ref)
    for pr in (fem, tib, tro, pat):
        report["profiles"][pr.name] = {"degree": pr.degree, "residual_sd_mm": pr.residual_sd * 1e3, "n_points": pr.n_points,
                                       "domain_mm": [pr.domain[0] * 1e3, pr.domain[1] * 1e3]}

    if points_dir is not None:
        from .atomic import write_text

        for pr in (fem, tib, tro, pat):
            write_text(Path(points_dir) / f"{pr.name.replace('.', '-').replace('_', '-')}.csv",
                       "x_m,y_m\n" + "".join(f"{a:.9g},{b:.9g}\n" for a, b in zip(pr.x, pr.y)))

    name = name or f"{osim.stem}-sagittal"
    toml = _toml(name, src, knee, bodies, m_t, com_t, izz_t, m_p, com_p, izz_p, fem, tib, tro, pat, tf, pt, dropped, quads, f_tot, ins,
                 q_femur3, report, tibiofemoral_contact, pf_law, E, nu, h_pair, h_nom, widths)
    return ImportResult(toml, report, [fem, tib, tro, pat], proj)


def _toml(name, src, knee, bodies, m_t, com_t, izz_t, m_p, com_p, izz_p, fem, tib, tro, pat, tf, pt, dropped, quads, f_tot, ins,
          q_femur3, report, tf_law, pf_law, E, nu, h_pair, h_nom, widths) -> str:
    T, R, A = "transcribed", "reconstructed", "assumed"
    st = report["start"]
    plen_note = ", OpenSim's path length at the default pose, wrapping included" if report["path_lengths"] == "opensim" else \
        ", straight through the path points"
    L = []
    L.append(f"# {name}: written by `kneedyn import-opensim {src} --plane sagittal` (kneedyn.osim_import).")
    L.append("# Frames: kneedyn femur (x, y) = (X, -Y) of femur_distal_r; tibia (x', y') = (-(X - C_X), Y - C_Y) about the")
    L.append("# tibia's mass centre C at the default pose; patella (x'', y'') = (-Y, -X) about its mass centre (docs/opensim.md).")
    L.append(f"# {len(knee.bundles)} Blankevoort1991Ligament bundles read: {len(tf)} femur-tibia bundles carried as ligaments,")
    L.append(f"# {len(pt)} patellar tendon bundles merged into [patella.tendon], {len(dropped)} not carried "
             f"({', '.join(p.name for p in dropped) or 'none'}): kneedyn has no patella-femur ligament element.")
    L.append("")
    L.append("[meta]")
    L.append(f"name = {json.dumps(name)}")
    L.append(f"title = {json.dumps(f'The {knee.path.stem} knee of OpenSim JAM in the sagittal plane')}")
    L.append("citation = " + json.dumps(
        "Lenhart RL, Kaiser J, Smith CR, Thelen DG (2015). Prediction and validation of load-dependent behavior of the "
        "tibiofemoral and patellofemoral joints during movement. Ann Biomed Eng 43(11):2675-2685. Model files: OpenSim JAM "
        "(opensim-jam-org/jam-resources, Apache-2.0), imported by kneedyn import-opensim"))
    L.append("")
    L.append("[tibia]")
    L.append("mass = " + _q(m_t, "kg", T, f"{src}: {bodies.tibia_shaft} {knee.body_mass[bodies.tibia_shaft]:.6g} kg + "
                                       f"{bodies.tibia} {knee.body_mass[bodies.tibia]:.4g} kg (welded); the foot is not included"))
    L.append("inertia = " + _q(izz_t, "kg m^2", R, f"{src}: Izz of {bodies.tibia_shaft} and {bodies.tibia} about their common mass centre "
                                             f"(parallel axes), mass centre at X = {com_t[0]:.6g}, Y = {com_t[1]:.6g} m of {bodies.femur}"))
    L.append("")
    for sec, pr in (("femur_profile", fem), ("tibia_profile", tib)):
        L.append(f"[{sec}]")
        L.append("coefficients = " + _q(list(pr.coefficients), "m^(1-k)", R,
                                        f"{pr.source}; {pr.n_points} points fitted by the paper's F test (kneedyn.fit, 95 %): degree "
                                        f"{pr.degree}, residual sd {pr.residual_sd * 1e3:.3f} mm"))
        L.append("domain = " + _q(list(pr.domain), "m", R, "the fitted points' range"))
        L.append("")
    L.append("[start]")
    L.append("femur_x = " + _q(st["femur_x"], "m", R, f"where the profiles come nearest at the default pose (gap {st['tf_gap_m'] * 1e3:.2f} mm; "
                                                     "negative: they overlap): the tangents are parallel there, full extension"))
    L.append("tibia_x = " + _q(st["tibia_x"], "m", R, "the tibial point under femur_x at the default pose"))
    L.append("")
    for p in tf:
        L.append(f"[ligaments.{p.name}]")
        L.append('law = "blankevoort1991"')
        L.append(f"bundle = {json.dumps(p.group)}")
        bd = next(b for b in knee.bundles if b.name == p.name)
        fem_end, tib_end = (p.a, p.b) if p.ends[0] == "femur" else (p.b, p.a)
        ksrc = f"{src}: linear_stiffness {bd.stiffness:g} N"
        if p.stiffness_2d != bd.stiffness:
            ksrc += f", scaled by slack_2d / slack_3d so that the force per metre of lengthening is kept ({p.note})"
        L.append("stiffness = " + _q(p.stiffness_2d, "N", T if p.stiffness_2d == bd.stiffness else R, ksrc))
        L.append("tibia = " + _q(list(tib_end), "m", R, f"{src}: the path point on the tibia, projected (z dropped)"))
        L.append("femur = " + _q(list(fem_end), "m", R, f"{src}: the path point on the femur, projected (z dropped)"))
        L.append("slack_length = " + _q(p.slack_2d, "m", R,
                                        f"keeps the reference strain {p.strain_ref:.4f} of {src} (slack {bd.slack_length:.6g} m, 3-D path "
                                        f"{p.length_3d:.6g} m{plen_note}): projected length {p.length_2d:.6g} m / (1 + strain)"
                                        + (f"; {p.note}" if p.note and p.stiffness_2d == bd.stiffness else "")))
        L.append("transition_strain = " + _q(bd.transition_strain, "1", T if "transition_strain" not in bd.defaults else A,
                                             f"{src}" if "transition_strain" not in bd.defaults else
                                             "the Blankevoort1991Ligament class default, which the file uses"))
        L.append("damping = " + _q(bd.damping, "N s", T if "damping_coefficient" not in bd.defaults else A,
                                   f"{src}" if "damping_coefficient" not in bd.defaults else
                                   "the Blankevoort1991Ligament class default damping_coefficient (N s per unit strain), which the file uses"))
        L.append("")
    # the patella
    L.append("[patella]")
    L.append("mass = " + _q(m_p, "kg", T, f"{src}: {bodies.patella} mass"))
    L.append("inertia = " + _q(izz_p, "kg m^2", T, f"{src}: {bodies.patella} Izz (its frame is parallel to the femur's at the default pose)"))
    L.append("")
    L.append("[patella.profile]")
    L.append("coefficients = " + _q(list(pat.coefficients), "m^(1-k)", R, f"{pat.source}; {pat.n_points} points, F test: degree {pat.degree}, "
                                                                        f"residual sd {pat.residual_sd * 1e3:.3f} mm"))
    L.append("domain = " + _q(list(pat.domain), "m", R, "the fitted points' range"))
    L.append("")
    L.append("[patella.trochlea]")
    L.append("coefficients = " + _q(list(tro.coefficients), "m^(1-k)", R, f"{tro.source}; {tro.n_points} points, F test: degree {tro.degree}, "
                                                                        f"residual sd {tro.residual_sd * 1e3:.3f} mm"))
    L.append("domain = " + _q(list(tro.domain), "m", R, "the fitted points' range"))
    L.append("frame_origin = " + _q([0.0, 0.0], "m", R, "the femur frame's origin: u = Y, w = X of femur_distal_r"))
    L.append("frame_angle = " + _q(-90.0, "deg", R, "u points proximally (-y), w anteriorly (+x)"))
    L.append("")
    L.append("[patella.start]")
    L.append("trochlea_u = " + _q(st["trochlea_u"], "m", R, f"where patella and trochlea come nearest at the default pose (gap "
                                                          f"{st['pf_gap_m'] * 1e3:.2f} mm)"))
    L.append("patella_x = " + _q(st["patella_x"], "m", R, "the patellar point opposite trochlea_u at the default pose"))
    L.append("")
    ks = sum(b.stiffness for b in knee.bundles if b.name in {p.name for p in pt})
    w = {p.name: next(b.stiffness for b in knee.bundles if b.name == p.name) / ks for p in pt}
    pa = np.sum([w[p.name] * np.array(p.a if p.ends[0] == "patella" else p.b) for p in pt], axis=0)
    ta = np.sum([w[p.name] * np.array(p.b if p.ends[0] == "patella" else p.a) for p in pt], axis=0)
    strain = sum(w[p.name] * p.strain_ref for p in pt)
    pa3 = np.array([com_p[0] - pa[1], com_p[1] - pa[0]])
    ta3 = np.array([com_t[0] - ta[0], com_t[1] + ta[1]])
    l2 = float(np.linalg.norm(pa3 - ta3))
    bd0 = next(b for b in knee.bundles if b.name == pt[0].name)
    report["patellar_tendon"] = {"stiffness_N": ks, "strain_ref": strain, "length_2d_m": l2, "slack_2d_m": l2 / (1 + strain)}
    names = ", ".join(p.name for p in pt)
    L.append("[patella.tendon]")
    L.append('law = "blankevoort1991"')
    L.append("stiffness = " + _q(ks, "N", R, f"{src}: the linear_stiffness of {names}, summed (parallel bundles)"))
    L.append("patella = " + _q(list(pa), "m", R, f"{src}: the stiffness-weighted mean of the bundles' patellar points, projected"))
    L.append("tibia = " + _q(list(ta), "m", R, f"{src}: the stiffness-weighted mean of the bundles' tibial points, projected"))
    L.append("slack_length = " + _q(l2 / (1 + strain), "m", R, f"keeps the bundles' stiffness-weighted reference strain {strain:.4f}: "
                                                               f"the merged line's projected length {l2:.6g} m / (1 + strain)"))
    L.append("transition_strain = " + _q(bd0.transition_strain, "1", A, "the Blankevoort1991Ligament class default, which the file uses"))
    L.append("damping = " + _q(bd0.damping * len(pt), "N s", A, f"the class default damping_coefficient of each of the {len(pt)} bundles, summed"))
    L.append("")
    qn = ", ".join(f"{m.name} {m.max_isometric_force:g} N" for m in quads)
    qp = to_patella2d(np.array([ins[0], ins[1], 0.0]), com_p)
    L.append(f"# the quadriceps: {qn}; max isometric force together {f_tot:g} N (kneedyn drives its magnitude)")
    L.append("[patella.quadriceps]")
    L.append("patella = " + _q(list(qp), "m", R, f"{src}: the insertions of {', '.join(m.name for m in quads)} on the patella, "
                                                 "weighted by max isometric force, projected"))
    L.append("femur = " + _q(list(to_femur2d(np.array([q_femur3[0], q_femur3[1], 0.0]))), "m", R,
                             f"{src}: 0.2 m along the force-weighted mean direction from each insertion to the path point before it, "
                             "at the default pose"))
    L.append("")
    L.append("[patella.contact]")
    L.append(f"law = {json.dumps(pf_law)}")
    L.extend(_layer(E, nu, h_pair, h_nom, widths["patellofemoral"], src, "patellar cartilage mesh"))
    L.append("")
    if tf_law != "rigid":
        L.append("[contact]")
        L.append(f"law = {json.dumps(tf_law)}")
        L.extend(_layer(E, nu, h_pair, h_nom, widths["tibiofemoral"], src, "tibial cartilage mesh (both compartments)"))
        L.append("")
    else:
        L.append("# [contact]: the paper's rigid tibiofemoral contact (import-opensim --tibiofemoral-contact rigid), so that kneedyn")
        L.append("# verify applies; the file's elastic foundation is kept for the patellofemoral pair")
        L.append("")
    L.append("[solver]")
    L.append("dt = " + _q(1e-5, "s", A, "as knee-with-patella: the patella's stiffest mode needs omega dt <= 0.2"))
    hams = report["tibial_lines"]
    if hams:
        L.append("")
        L.append("# muscles ending on the tibia (not carried as loads; add them as [[loads]] kind = \"line\" if needed):")
        L.append("# " + ", ".join(f"{k} {v:g} N" for k, v in hams.items()))
    return "\n".join(L) + "\n"


def _layer(E, nu, h_pair, h_nom, width, src, what) -> list[str]:
    return [
        "modulus = " + _q(E, "Pa", "transcribed", f"{src}: Smith2018ContactMesh elastic_modulus"),
        "poisson = " + _q(nu, "1", "transcribed", f"{src}: Smith2018ContactMesh poissons_ratio"),
        "thickness = " + _q(h_pair, "m", "reconstructed", f"{src}: two layers of the nominal thickness {h_nom * 1e3:g} mm in series "
                                                           "(the file uses the variable thickness between the cartilage and bone meshes)"),
        "width = " + _q(width, "m", "reconstructed", f"the mediolateral extent of the {what} (1 mm slices that it crosses)"),
    ]
