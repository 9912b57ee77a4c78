"""The planar multibody assembly: element tables in, residual and tangent out.

The model is data: moving rigid **bodies** (the femur is the ground, body -1), articular
**profiles** attached to bodies, and **elements** acting between bodies: contact pairs (a profile
against a profile, each pair with its law), two-point force elements (ligaments, tendons, each
with its law and parameter row) and body loads (a time history applied as a force or a moment),
plus gravity. :class:`Elements` lists them as plain frozen data; :func:`build_system` packs them
into one :class:`System`, a named tuple of arrays the compiled code reads by field name.

For a state (q, q', q'', algebraic unknowns; time through the load magnitudes) :func:`assemble`
loops over the element tables, switching on each element's law, and writes the residual

    R = [ M q'' - Q(q, q', lambda, t) ;  constraint rows of the contact pairs ]

and its tangent blocks K = dR/dz (coordinates and algebraic unknowns) and C = dR/dq' (only when
a rate-dependent law is present); dR/dq'' is the diagonal mass ``System.mass``. The unknown
vector z holds the body coordinates first (body b: z[3b:3b+3] = (x, y, theta) of its centre of
mass in the femur frame), then each contact pair's algebraic unknowns at ``ct_z``; ``kind``
says what each unknown is (a length, an angle, a multiplier force, a contact abscissa), which is
all a stepper needs to know about them. Energies and outputs come from the same elements.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np

from numba.core import cgutils, types
from numba.extending import intrinsic

from .._jit import BorrowedArray, call_type, jit, jit_inner, jit_inner_py, jit_ir
from ..errors import InputError, check_name
from .contact import (N_CONTACT_PARAMS, PAR_CHI, PAR_DISSIPATION, PAR_EXPONENT, PAR_STIFFNESS, ContactLaw,
                      add_compliant_contact, add_rigid_contact, contact_gap, contact_rate, elastic_energy, femoral_normal,
                      hertz_force, is_damped)
from .ligaments import N_LAW_PARAMS, LigamentLaw, add_two_point, law_energy, law_force, two_point_geometry
from .loads import N_LOAD_GEOM, BodyLoad, LoadShape, add_body_load, load_limits, load_value, next_jump
from .profiles import PolynomialProfile, poly_eval

GROUND = -1  #: the femur


class Unknown(IntEnum):
    """What an unknown of the system is (sets its Newton floor and how a stepper predicts it)."""

    LENGTH = 0  #: a body's position coordinate [m]
    ANGLE = 1  #: a body's rotation [rad]
    FORCE = 2  #: a constraint multiplier (a contact force) [N]
    ABSCISSA = 3  #: a contact point's abscissa on its profile [m]


# ---------------------------------------------------------------- plain data


@dataclass(frozen=True)
class Body:
    """A moving rigid body: mass [kg], inertia about its centre of mass [kg m^2], starting pose
    (x [m], y [m], theta [rad]) of its centre of mass in the femur frame, and the result columns
    of its coordinates and velocities. ``flexion``: theta - 180 deg is reported as ``flexion``."""

    name: str
    mass: float
    inertia: float
    pose: tuple[float, float, float]
    columns: tuple[str, str, str]
    velocity_columns: tuple[str, str, str]
    flexion: bool = False


@dataclass(frozen=True)
class AttachedProfile:
    """An articular profile fixed in a body's frame (``body`` = -1: the femur).

    ``frame`` = (x, y [m], angle [rad]): a profile on the femur may be written in a frame of its
    own, with that origin and rotation in the femur frame (a surface the femur frame's y = f(x)
    cannot describe, such as the trochlea, which faces anteriorly). A moving body's profile is in
    the body's frame (choose the body frame instead)."""

    name: str
    body: int
    profile: PolynomialProfile
    frame: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def framed(self) -> bool:
        return any(float(v) != 0.0 for v in self.frame)


@dataclass(frozen=True)
class ContactPair:
    """Profile ``profiles[0]`` (on the ground) against profile ``profiles[1]`` under ``law``.

    ``start``: the contact abscissae (on profile i, on profile j) [m] at the start; ``columns``:
    result names of (multiplier, abscissa i, abscissa j)."""

    name: str
    law: ContactLaw
    profiles: tuple[int, int]
    start: tuple[float, float]
    columns: tuple[str, str, str]
    params: tuple[float, ...] = ()


@dataclass(frozen=True)
class ForceElement:
    """A two-point tension element from ``point_a`` of ``body_a`` to ``point_b`` of ``body_b``
    (local coordinates [m]; body -1: the femur), with its law, parameter row and slack length."""

    name: str
    law: LigamentLaw
    params: tuple[float, ...]
    body_a: int
    point_a: tuple[float, float]
    body_b: int
    point_b: tuple[float, float]
    slack_length: float
    bundle: str | None = None  #: the ligament this fibre belongs to (result column F_<bundle>)


@dataclass(frozen=True)
class Elements:
    """Everything the assembly needs, as plain data."""

    bodies: tuple[Body, ...]
    profiles: tuple[AttachedProfile, ...]
    contacts: tuple[ContactPair, ...]
    forces: tuple[ForceElement, ...]
    loads: tuple[BodyLoad, ...]
    gravity: tuple[float, float] = (0.0, 0.0)
    #: derived outputs of an element group (e.g. :class:`~kneedyn.model.patella.PatellaOutputs`):
    #: each has ``columns`` (name -> unit), ``table(el, cols)`` (those columns from a run's) and
    #: ``peaks(el)``/``peak_times(el)`` (scalar output -> the column whose largest value, or its
    #: time, it is); the result layer asks them, and knows no element group by name
    outputs: tuple = ()

    def output_recipe(self) -> dict[str, dict[str, str]]:
        """The scalar outputs :attr:`outputs` add: ``{"peaks": {output: column}, "peak_times":
        {output: column}}`` (recorded in a result's metadata, so a table read back gives them too)."""
        peaks = {k: v for o in self.outputs for k, v in o.peaks(self).items()}
        times = {k: v for o in self.outputs for k, v in o.peak_times(self).items()}
        return {"peaks": peaks, "peak_times": times}

    def bundles(self) -> dict[str, list[int]]:
        """Bundle name -> indices of its fibres, in order of first appearance."""
        out: dict[str, list[int]] = {}
        for k, f in enumerate(self.forces):
            if f.bundle:
                out.setdefault(f.bundle, []).append(k)
        return out

    def unknown_kinds(self) -> np.ndarray:
        kinds = [Unknown.LENGTH, Unknown.LENGTH, Unknown.ANGLE] * len(self.bodies)
        for c in self.contacts:
            kinds += [Unknown.FORCE, Unknown.ABSCISSA, Unknown.ABSCISSA][: c.law.unknowns]
        return np.array([int(k) for k in kinds], dtype=np.int64)

    def flexion_index(self) -> int:
        """The unknown holding the rotation of the body whose theta - 180 deg is the flexion (the
        first body marked ``flexion``), from the unknowns' kinds."""
        kinds = self.unknown_kinds()
        for b, body in enumerate(self.bodies):
            if body.flexion:
                return 3 * b + [int(k) for k in kinds[3 * b: 3 * b + 3]].index(int(Unknown.ANGLE))
        raise InputError("bodies", "no body is marked as the one whose rotation is the flexion.")

    def start_vector(self) -> np.ndarray:
        """z at the start: the bodies' poses, zero multipliers, the starting contact abscissae."""
        z = [v for b in self.bodies for v in b.pose]
        for c in self.contacts:
            if c.law.unknowns:
                z += [0.0, *c.start]
        return np.array(z, dtype=np.float64)

    def describe(self) -> dict:
        return {
            "bodies": [b.name for b in self.bodies],
            "contacts": {c.name: c.law.key for c in self.contacts},
            "force_elements": {f.name: f.law.key for f in self.forces},
            "loads": {ld.name: ld.kind.name.lower() for ld in self.loads},  # the histories: metadata["loads"]
            "gravity_m_per_s2": list(self.gravity),
            **({"outputs": self.output_recipe()} if self.outputs else {}),
        }


class System(NamedTuple):
    """The compiled model: element tables by name (SI units). Built by :func:`build_system`.

    Constant during a run: what a run changes as it goes is in its :class:`RunState`."""

    nq: int  #: number of body coordinates
    mass: np.ndarray  #: (nq,) diagonal mass matrix dR/dq''
    kind: np.ndarray  #: (n,) :class:`Unknown` of each unknown
    prof_c: np.ndarray  #: (n_prof, max_coeffs) zero-padded ascending coefficients
    prof_n: np.ndarray  #: (n_prof,) number of coefficients
    prof_dom: np.ndarray  #: (n_prof, 2) declared domains [m]
    prof_frame: np.ndarray  #: (n_prof, 5) a femoral profile's frame: origin (x, y) [m], angle [rad], its cos and sin
    ct_law: np.ndarray  #: (n_contact,) :class:`ContactLaw`
    ct_prof: np.ndarray  #: (n_contact, 2) profile i (ground), profile j
    ct_body: np.ndarray  #: (n_contact,) the body carrying profile j
    ct_par: np.ndarray  #: (n_contact, 4) law parameters
    ct_z: np.ndarray  #: (n_contact,) index of the pair's first unknown and constraint row (-1: none)
    ct_framed: np.ndarray  #: (n_contact,) 1: the pair's femoral profile has a frame of its own (int64: numba types a bool array by a slow path, about 20 us per call taking S)
    fe_law: np.ndarray  #: (n_force,) :class:`LigamentLaw`
    fe_body: np.ndarray  #: (n_force, 2) bodies a, b (-1: ground)
    fe_pt: np.ndarray  #: (n_force, 4) point on a (x, y), point on b (x, y), local [m]
    fe_par: np.ndarray  #: (n_force, N_LAW_PARAMS) law parameters
    fe_l0: np.ndarray  #: (n_force,) slack lengths [m]
    ld_kind: np.ndarray  #: (n_load,) :class:`BodyLoadKind`
    ld_body: np.ndarray  #: (n_load,)
    ld_geom: np.ndarray  #: (n_load, 4) direction and point (force) or sign (moment)
    ld_shape: np.ndarray  #: (n_load,) :class:`LoadShape` of the history
    ld_par: np.ndarray  #: (n_load, 4) (amplitude, duration, decay, start)
    ld_tt: np.ndarray  #: tabulated histories' times, concatenated [s]
    ld_tv: np.ndarray  #: and values
    ld_toff: np.ndarray  #: (n_load + 1,) offsets into ld_tt / ld_tv
    grav: np.ndarray  #: (2,) gravitational acceleration in the femur frame [m/s^2]
    has_gravity: bool
    has_rate: bool  #: some force element or contact depends on a rate (C is needed)
    has_unilateral: bool  #: some pair is rigid-unilateral (the stepper watches its lift-offs and impacts)


class RunState(NamedTuple):
    """What a run changes as it goes, apart from the model (the :class:`System` is never written
    during a run): each contact pair's mode and impact memory. Every compiled function that
    reads them takes it (``X``, after ``S``); a run makes its own (:func:`new_run_state`, in
    the stepper's work space), so one System serves any number of runs, threads included."""

    ct_open: np.ndarray  #: (n_contact,) int64: 1 while a rigid-unilateral pair is apart (0: in contact, as at the start)
    ct_mem: np.ndarray  #: (n_contact,) a restitution law's memory: the approach rate [m/s] at the impact's start


@jit_ir
def new_run_state(S):
    """The state at a run's start: every pair in contact, no impact remembered."""
    nc = S.ct_law.shape[0]
    return RunState(np.zeros(nc, dtype=np.int64), np.zeros(nc))


def run_state(S: System, ct_open=None, ct_mem=None) -> RunState:
    """A :class:`RunState` for ``S`` from Python (a row of a finished run, a test): the modes
    ``ct_open`` (1: apart) and memories ``ct_mem`` [m/s] given, the start's otherwise."""
    nc = S.ct_law.shape[0]
    return RunState(np.ascontiguousarray(np.zeros(nc) if ct_open is None else ct_open, dtype=np.int64),
                    np.ascontiguousarray(np.zeros(nc) if ct_mem is None else ct_mem, dtype=np.float64))


def _profile_table(profiles: tuple[AttachedProfile, ...]):
    width = max((len(p.profile.coefficients) for p in profiles), default=1)
    c = np.zeros((len(profiles), width))
    for k, p in enumerate(profiles):
        c[k, : len(p.profile.coefficients)] = p.profile.coefficients
    n = np.array([len(p.profile.coefficients) for p in profiles], dtype=np.int64)
    dom = np.array([p.profile.domain for p in profiles], dtype=np.float64).reshape(len(profiles), 2)
    frame = np.array([(*p.frame, math.cos(p.frame[2]), math.sin(p.frame[2])) for p in profiles],
                     dtype=np.float64).reshape(len(profiles), 5)
    return c, n, dom, frame


def _is_index(value, low: int, high: int) -> bool:
    """An integer index the compiled tables can hold (the kernels do no bounds checks)."""
    return not isinstance(value, bool) and isinstance(value, (int, np.integer)) and low <= value < high


def _index(value, field: str, low: int, high: int, what: str) -> None:
    """Refuse an index that is not :func:`_is_index`."""
    if not _is_index(value, low, high):
        raise InputError(field, f"{what} must be an index from {low} to {high - 1}, got {value!r}.")


def check_indices(el: Elements) -> None:
    """Every index that reaches compiled code, checked once, with the element it belongs to."""
    nb, npf = len(el.bodies), len(el.profiles)
    if nb == 0:
        raise InputError("bodies", "the model needs at least one moving body.")
    bodies = f"the body (-1: the femur, 0 to {nb - 1}: {', '.join(b.name for b in el.bodies)})"
    for p in el.profiles:
        _index(p.body, f"profiles.{p.name}.body", GROUND, nb, bodies)
    for c in el.contacts:
        if len(c.profiles) != 2:
            raise InputError(f"contacts.{c.name}.profiles", "a contact pair names two profiles.")
        for j in c.profiles:
            _index(j, f"contacts.{c.name}.profiles", 0, npf, "a contact pair's profile")
    for f in el.forces:
        _index(f.body_a, f"force_elements.{f.name}.body_a", GROUND, nb, bodies)
        _index(f.body_b, f"force_elements.{f.name}.body_b", GROUND, nb, bodies)
    moving = ", ".join(f"{k} ({b.name})" for k, b in enumerate(el.bodies))
    for ld in el.loads:
        if not _is_index(ld.body, 0, nb):
            raise InputError(f"loads.{ld.name}.body", f"load {ld.name!r} acts on body {ld.body!r}, and this model's moving "
                             f"bodies are {moving}.")
    for kind, items in (("bodies", el.bodies), ("profiles", el.profiles), ("contacts", el.contacts),
                        ("force_elements", el.forces), ("loads", el.loads)):
        for item in items:
            check_name(item.name, f"{kind}.{item.name}")
    for f in el.forces:
        if f.bundle is not None:
            check_name(f.bundle, f"force_elements.{f.name}.bundle")




def build_system(el: Elements) -> System:
    """Pack :class:`Elements` into the compiled structure (after :func:`check_indices`)."""
    check_indices(el)
    nb = len(el.bodies)
    mass = np.array([v for b in el.bodies for v in (b.mass, b.mass, b.inertia)], dtype=np.float64)
    prof_c, prof_n, prof_dom, prof_frame = _profile_table(el.profiles)
    for p in el.profiles:
        if p.body != GROUND and p.framed:
            raise InputError(f"profiles.{p.name}.frame", "only a profile on the femur can have a frame of its own; "
                             "a moving body's profile is written in the body's frame.")
    nc = len(el.contacts)
    ct_z = np.full(nc, -1, dtype=np.int64)
    iz = 3 * nb
    for k, c in enumerate(el.contacts):
        if el.profiles[c.profiles[0]].body != GROUND:
            raise InputError(f"contacts.{c.name}", "the first profile of a contact pair must be on the femur (the ground).")
        if c.law.unknowns:
            ct_z[k] = iz
            iz += c.law.unknowns
        body = el.profiles[c.profiles[1]].body
        if c.law == ContactLaw.RIGID_UNILATERAL and sum(el.profiles[d.profiles[1]].body == body for d in el.contacts) > 1:
            raise InputError(f"contacts.{c.name}", "a rigid-unilateral pair's impacts act on its body alone: the body "
                             "carrying it may touch the femur through no other pair.")
    ct_par = np.zeros((nc, N_CONTACT_PARAMS))  # slots: kneedyn.model.contact.PAR_*
    for k, c in enumerate(el.contacts):
        ct_par[k, : len(c.params)] = c.params
    nf = len(el.forces)
    fe_par = np.zeros((nf, N_LAW_PARAMS))
    for k, f in enumerate(el.forces):
        fe_par[k, : len(f.params)] = f.params
    nl = len(el.loads)
    tables = [ld.history.table() if ld.history.kind == LoadShape.TABLE else (np.zeros(0), np.zeros(0)) for ld in el.loads]
    toff = np.zeros(nl + 1, dtype=np.int64)
    for k, (tt, _) in enumerate(tables):
        toff[k + 1] = toff[k] + tt.shape[0]
    grav = np.array(el.gravity, dtype=np.float64)
    return System(
        nq=3 * nb,
        mass=mass,
        kind=el.unknown_kinds(),
        prof_c=prof_c, prof_n=prof_n, prof_dom=prof_dom, prof_frame=prof_frame,
        ct_law=np.array([int(c.law) for c in el.contacts], dtype=np.int64),
        ct_prof=np.array([c.profiles for c in el.contacts], dtype=np.int64).reshape(nc, 2),
        ct_body=np.array([el.profiles[c.profiles[1]].body for c in el.contacts], dtype=np.int64),
        ct_par=ct_par,
        ct_z=ct_z,
        ct_framed=np.array([el.profiles[c.profiles[0]].framed for c in el.contacts], dtype=np.int64),
        fe_law=np.array([int(f.law) for f in el.forces], dtype=np.int64),
        fe_body=np.array([(f.body_a, f.body_b) for f in el.forces], dtype=np.int64).reshape(nf, 2),
        fe_pt=np.array([(*f.point_a, *f.point_b) for f in el.forces], dtype=np.float64).reshape(nf, 4),
        fe_par=fe_par,
        fe_l0=np.array([f.slack_length for f in el.forces], dtype=np.float64),
        ld_kind=np.array([int(ld.kind) for ld in el.loads], dtype=np.int64),
        ld_body=np.array([ld.body for ld in el.loads], dtype=np.int64),
        ld_geom=np.array([ld.geometry() for ld in el.loads], dtype=np.float64).reshape(nl, N_LOAD_GEOM),
        ld_shape=np.array([int(ld.history.kind) for ld in el.loads], dtype=np.int64),
        ld_par=np.array([ld.history.params() for ld in el.loads], dtype=np.float64).reshape(nl, 4),
        ld_tt=np.concatenate([t for t, _ in tables] + [np.zeros(0)]).astype(np.float64),
        ld_tv=np.concatenate([v for _, v in tables] + [np.zeros(0)]).astype(np.float64),
        ld_toff=toff,
        grav=grav,
        has_gravity=bool(np.any(grav != 0.0)),
        has_rate=any(f.law.rate_dependent for f in el.forces) or any(c.law.rate_dependent for c in el.contacts),
        has_unilateral=any(c.law == ContactLaw.RIGID_UNILATERAL for c in el.contacts),
    )


def stack_systems(systems: list[System]) -> System | None:
    """Systems of one structure as one: every table gains a leading run axis, and the flags
    become (runs,) int64 arrays; :func:`system_row` takes run ``r`` back out in compiled code.
    None when the tables' shapes differ (another structure)."""
    S0 = systems[0]
    if any(S.nq != S0.nq for S in systems):
        return None
    fields = {}
    for name in System._fields[1:]:
        first = getattr(S0, name)
        if isinstance(first, np.ndarray):
            if any(getattr(S, name).shape != first.shape for S in systems):
                return None
            fields[name] = np.stack([getattr(S, name) for S in systems])
        else:
            fields[name] = np.array([getattr(S, name) for S in systems], dtype=np.int64)
    return System(nq=S0.nq, **fields)


@jit_ir
def system_row(B, r):
    """Run ``r`` of a :func:`stack_systems` batch: views of its tables, its flags as bools."""
    return System(
        B.nq, B.mass[r], B.kind[r], B.prof_c[r], B.prof_n[r], B.prof_dom[r], B.prof_frame[r],
        B.ct_law[r], B.ct_prof[r], B.ct_body[r], B.ct_par[r], B.ct_z[r], B.ct_framed[r],
        B.fe_law[r], B.fe_body[r], B.fe_pt[r], B.fe_par[r], B.fe_l0[r],
        B.ld_kind[r], B.ld_body[r], B.ld_geom[r], B.ld_shape[r], B.ld_par[r], B.ld_tt[r], B.ld_tv[r], B.ld_toff[r],
        B.grav[r], B.has_gravity[r] != 0, B.has_rate[r] != 0, B.has_unilateral[r] != 0,
    )


# ---------------------------------------------------------------- borrowed tables


def _borrow(context, builder, fromty, toty, val):
    """The value ``val`` of type ``fromty`` as its borrowed type ``toty``: an array's fields with
    a null memory-info and parent, a tuple's items each so."""
    if isinstance(fromty, BorrowedArray) or not isinstance(fromty, (types.Array, types.BaseTuple)):
        return val
    if isinstance(fromty, types.BaseTuple):
        items = [_borrow(context, builder, f, t, builder.extract_value(val, i)) for i, (f, t) in enumerate(zip(fromty, toty))]
        return context.make_tuple(builder, toty, items)
    src = context.make_array(fromty)(context, builder, value=val)
    dst = context.make_array(toty)(context, builder)
    dst.meminfo = cgutils.get_null_value(dst.meminfo.type)
    dst.parent = cgutils.get_null_value(dst.parent.type)
    dst.nitems = src.nitems
    dst.itemsize = src.itemsize
    dst.data = src.data
    dst.shape = src.shape
    dst.strides = src.strides
    return dst._getvalue()


@intrinsic
def borrowed_array(typingctx, arr):
    """A view of ``arr`` without ownership (no reference count): reading a table then costs no
    atomic reference-count updates, and Numba emits none (:class:`BorrowedArray`). Valid only
    while the owner keeps ``arr`` alive. A named tuple (a ``System``, a ``Work``) is made a
    :class:`BorrowedTuple` of such views."""
    if not isinstance(arr, (types.Array, types.BaseNamedTuple)):
        return None
    view = call_type(arr, borrow=True)
    if view == arr:
        return arr(arr), lambda context, builder, sig, args: args[0]
    return view(arr), lambda context, builder, sig, args: _borrow(context, builder, sig.args[0], sig.return_type, args[0])


#: ``S`` with every table as a borrowed view (:func:`borrowed_array`): the compiled solvers
#: rebind their system with it once at entry, while their caller holds it, and the element loops
#: then read the tables as often as they like without the atomic reference-count update Numba
#: makes for every array taken out of a structure or bound to an inlined argument (which
#: otherwise costs more than the physics in the stepper's hot loop). The intrinsic itself, not an
#: inlined wrapper: binding a wrapper's argument counted the plain system's 30 references
borrowed = borrowed_array

#: a :class:`RunState` as borrowed views (:func:`borrowed`), while the caller holds it
borrowed_state = borrowed_array


# ---------------------------------------------------------------- compiled assembly
#
# ``with_tangent`` (and the like) are passed as ``np.bool_``, never as the literals True/False:
# Numba compiles a function once per literal value it is called with, and the one runtime
# branch costs nothing measurable, where a second copy of every element function costs compile
# time.
#
# Every function here is inlined into its caller (``jit_inner``) and reads the tables of ``S``
# into locals before its loops, indexing them with scalars only: a real call, or a row view of a
# table inside a loop, costs an atomic reference-count update per array, which in the stepper's
# hot loop is more than the physics.


@jit_ir
def body_trig(S, q, cs):
    """cs[b] = (cos, sin) of each body's rotation: computed once per state, read by every element."""
    for b in range(S.nq // 3):
        cs[b, 0] = math.cos(q[3 * b + 2])
        cs[b, 1] = math.sin(q[3 * b + 2])


@jit_inner
def add_force_elements(S, q, v, cs, Q, K, C, force, length, rate, with_tangent):
    """Every two-point element's generalized forces; its tension, length and rate into the outputs
    (the rate only when some law needs it)."""
    law = S.fe_law
    body = S.fe_body
    pt = S.fe_pt
    par = S.fe_par
    l0 = S.fe_l0
    with_rate = S.has_rate
    for m in range(law.shape[0]):
        F, L, Ld = add_two_point(law[m], par, m, l0[m], body[m, 0], pt[m, 0], pt[m, 1], body[m, 1], pt[m, 2], pt[m, 3],
                                 q, v, cs, Q, K, C, with_tangent, with_rate)
        force[m] = F
        length[m] = L
        rate[m] = Ld


@jit_ir
def body_load_loop(S, q, cs, mags, Q, K, with_tangent):
    """Every body load at its magnitude ``mags[k]``."""
    kind = S.ld_kind
    body = S.ld_body
    geom = S.ld_geom
    for k in range(kind.shape[0]):
        add_body_load(kind[k], body[k], geom, k, mags[k], q, cs, Q, K, with_tangent)


@jit_ir
def add_loads(S, q, cs, mags, Q, K, with_tangent):
    """Every body load at its magnitude ``mags[k]``, then gravity at each centre of mass."""
    body_load_loop(S, q, cs, mags, Q, K, with_tangent)
    if S.has_gravity:
        mass = S.mass
        grav = S.grav
        for b in range(S.nq // 3):
            Q[3 * b] += mass[3 * b] * grav[0]
            Q[3 * b + 1] += mass[3 * b] * grav[1]


@jit_ir
def pose_in_frame(fr, p, x, y, a):
    """A pose (x, y [m], angle [rad]) in the femur frame, expressed in the frame of profile ``p``
    (row of the table ``fr`` = ``System.prof_frame``)."""
    dx = x - fr[p, 0]
    dy = y - fr[p, 1]
    c = fr[p, 3]
    s = fr[p, 4]
    return c * dx + s * dy, -s * dx + c * dy, a - fr[p, 2]


@jit_ir
def vector_in_frame(fr, p, ux, uy):
    """A vector's femur-frame components in the frame of profile ``p``."""
    c = fr[p, 3]
    s = fr[p, 4]
    return c * ux + s * uy, -s * ux + c * uy


@jit_ir
def vector_from_frame(fr, p, ux, uy):
    """A vector's components in the frame of profile ``p`` back in the femur frame."""
    c = fr[p, 3]
    s = fr[p, 4]
    return c * ux - s * uy, s * ux + c * uy


@jit_inner
def add_framed_contact(S, X, k, z, v, cs, Q, R, K, C, with_tangent):
    """Pair ``k``, whose femoral profile has a frame of its own: the law's function works in that
    frame on a local copy (body pose, velocity, the pair's three unknowns), and its force, rows
    and tangents are rotated back. The frame is fixed, so the chain rule is the rotation itself:
    K = P K_local T with T = d(local)/d(femur) = diag(R^T, 1, I) and P = diag(R, 1, I)."""
    fr = S.prof_frame
    pi = S.ct_prof[k, 0]
    bj = S.ct_body[k]
    b = 3 * bj
    iz = S.ct_z[k]
    co = fr[pi, 3]
    si = fr[pi, 4]
    zl = np.empty(6)
    vl = np.empty(3)
    csl = np.empty((1, 2))
    Ql = np.zeros(3)
    Rl = np.zeros(6)
    Kl = np.zeros((6, 6))
    Cl = np.zeros((6, 3))
    zl[0], zl[1], zl[2] = pose_in_frame(fr, pi, z[b], z[b + 1], z[b + 2])
    for r in range(3):
        zl[3 + r] = z[iz + r]
    vl[0], vl[1] = vector_in_frame(fr, pi, v[b], v[b + 1])
    vl[2] = v[b + 2]
    csl[0, 0] = cs[bj, 0] * co + cs[bj, 1] * si  # cos, sin of (theta - phi)
    csl[0, 1] = cs[bj, 1] * co - cs[bj, 0] * si
    add_pair(S, X, k, np.int64(0), np.int64(3), zl, vl, csl, Ql, Rl, Kl, Cl, with_tangent)  # int64, not literals: one compiled add_pair
    qx, qy = vector_from_frame(fr, pi, Ql[0], Ql[1])
    Q[b] += qx
    Q[b + 1] += qy
    Q[b + 2] += Ql[2]
    for r in range(3):
        R[iz + r] = Rl[3 + r]
    if not with_tangent:
        return
    g = np.empty(6, dtype=np.int64)  # local index -> global index
    for r in range(3):
        g[r] = b + r
        g[3 + r] = iz + r
    _rotate_xy(Kl, co, si)
    for i in range(6):
        for j in range(6):
            K[g[i], g[j]] += Kl[i, j]
    if S.has_rate:
        _rotate_xy(Cl, co, si)
        for i in range(6):
            for j in range(3):
                C[g[i], b + j] += Cl[i, j]


@jit_inner
def _rotate_xy(A, co, si):
    """A local block's derivatives back in the femur frame: its first two columns (d/d x, y of
    the body, times T) and its first two rows (the body's force rows, P times)."""
    for i in range(A.shape[0]):
        ax = A[i, 0]
        ay = A[i, 1]
        A[i, 0] = co * ax - si * ay
        A[i, 1] = si * ax + co * ay
    for j in range(A.shape[1]):
        ax = A[0, j]
        ay = A[1, j]
        A[0, j] = co * ax - si * ay
        A[1, j] = si * ax + co * ay


@jit_inner
def pair_gap_rate(S, m, z, v):
    """The gap g [m] (> 0 apart) and penetration rate [m/s] of pair ``m`` at unknowns ``z`` and
    velocities ``v``, in its femoral profile's frame."""
    c = S.prof_c
    pf = S.ct_prof[m, 0]
    pt = S.ct_prof[m, 1]
    b = 3 * S.ct_body[m]
    iz = S.ct_z[m]
    x, y, a = z[b], z[b + 1], z[b + 2]
    vx, vy = v[b], v[b + 1]
    if S.ct_framed[m]:
        x, y, a = pose_in_frame(S.prof_frame, pf, x, y, a)
        vx, vy = vector_in_frame(S.prof_frame, pf, vx, vy)
    g = contact_gap(c, pf, S.prof_n[pf], pt, S.prof_n[pt], x, y, a, z[iz + 1], z[iz + 2])
    rate = contact_rate(c, pf, S.prof_n[pf], x, y, vx, vy, v[b + 2], z[iz + 1])
    return g, rate


_HERTZ = int(ContactLaw.HERTZ)


@jit_ir
def pair_constrained(S, X, k):
    """Pair ``k`` holds its profiles together now (``X``: the run's :class:`RunState`): the
    rigid law, or a rigid-unilateral pair in contact."""
    law = S.ct_law[k]
    return law == ContactLaw.RIGID or (law == ContactLaw.RIGID_UNILATERAL and X.ct_open[k] == 0)


@jit_inner
def add_pair(S, X, k, bj, iz, z, v, cs, Q, R, K, C, with_tangent):
    """Pair ``k``'s law on body ``bj`` with its unknowns at ``iz`` (the arrays: the system's, or a
    framed pair's local copies). A rigid-unilateral pair in contact is the rigid law; apart, it is
    the compliant law's closest points with no force (N = 0)."""
    c = S.prof_c
    nc = S.prof_n
    pi = S.ct_prof[k, 0]
    pj = S.ct_prof[k, 1]
    if pair_constrained(S, X, k):
        add_rigid_contact(c, pi, nc[pi], pj, nc[pj], bj, iz, z, cs, Q, R, K, with_tangent)
        return
    law = S.ct_law[k]
    # (a foundation's row: c0, h, R in the same slots; the kernels pass them on by position)
    k_h, e_h, c_h, chi = S.ct_par[k, PAR_STIFFNESS], S.ct_par[k, PAR_EXPONENT], S.ct_par[k, PAR_DISSIPATION], S.ct_par[k, PAR_CHI]
    if law == ContactLaw.RIGID_UNILATERAL:  # apart: Hertz with no stiffness (one inlined copy of the compliant law)
        law, k_h, e_h, c_h, chi = _HERTZ, 0.0, 1.5, 0.0, 0.0
    add_compliant_contact(c, pi, nc[pi], pj, nc[pj], bj, iz, z, v, cs, Q, R, K, C, law, k_h, e_h, c_h, chi, X.ct_mem[k],
                          with_tangent)


@jit_inner
def pair_normal_arm(S, m, z):
    """The gap's gradient in the coordinates of the body carrying pair ``m``, G = (n_x, n_y,
    a x n): the common normal n at the femoral contact point (femur frame) and the moment arm of
    a force along it about the body's centre (a = r_c - r0). An impulse P along n changes the
    body's velocities by M^-1 G^T P."""
    c = S.prof_c
    pf = S.ct_prof[m, 0]
    b = 3 * S.ct_body[m]
    xc = z[S.ct_z[m] + 1]
    x, y, a = z[b], z[b + 1], z[b + 2]
    if S.ct_framed[m]:
        x, y, a = pose_in_frame(S.prof_frame, pf, x, y, a)
    f1 = poly_eval(c, pf, S.prof_n[pf], xc)[0]
    nx, ny, _, _ = femoral_normal(c, pf, S.prof_n[pf], xc)
    arm = (xc - x) * ny - (f1 - y) * nx
    if S.ct_framed[m]:
        nx, ny = vector_from_frame(S.prof_frame, pf, nx, ny)
    return nx, ny, arm


@jit_ir
def add_contacts(S, X, z, v, cs, Q, R, K, C, with_tangent):
    """Every contact pair: its forces on the bodies and, for constraint laws, its rows."""
    for k in range(S.ct_law.shape[0]):
        if S.ct_framed[k]:
            add_framed_contact(S, X, k, z, v, cs, Q, R, K, C, with_tangent)
        else:
            add_pair(S, X, k, S.ct_body[k], S.ct_z[k], z, v, cs, Q, R, K, C, with_tangent)


@jit_ir
def update_contact_memory(S, X, z, v):
    """After an accepted step: each restitution law's pair records its approach rate while the
    profiles are apart, and keeps the last one through the impact that follows (delta'-). A
    contact touching since the start has recorded none: it is elastic until its first impact."""
    for m in range(S.ct_law.shape[0]):
        if S.ct_par[m, PAR_CHI] == 0.0:  # no restitution law (chi > 0 only for one)
            continue
        g, rate = pair_gap_rate(S, m, z, v)
        if g > 1e-12:  # apart (by more than round-off: the start touches, and is no impact)
            X.ct_mem[m] = max(rate, 0.0)


@jit_inner_py
def assemble(S, X, z, v, acc, mags, R, K, C, Q, cs, force, length, rate):
    """Residual R (n) and tangent K = dR/dz (n x n), C = dR/dq' (n x nq, rate laws only).

    ``X``: the run's :class:`RunState` (the pairs' modes and impact memories); ``z``: unknowns;
    ``v``, ``acc``: the coordinates' velocities and accelerations; ``mags``: the body loads'
    magnitudes at this time (:func:`load_magnitudes`). Q (nq) receives the
    generalized applied and contact forces, ``cs`` (n_body, 2) the bodies' cos and sin;
    ``force``, ``length``, ``rate`` each force element's tension [N], length [m] and
    lengthening rate [m/s] (0 unless a law depends on it).
    """
    S = borrowed(S)  # the caller holds S and X: their tables read without reference counts
    X = borrowed_state(X)
    nq = S.nq
    n = z.shape[0]
    for i in range(nq):
        Q[i] = 0.0
    for i in range(n):
        for j in range(n):
            K[i, j] = 0.0
    if S.has_rate:
        for i in range(C.shape[0]):
            for j in range(nq):
                C[i, j] = 0.0
    body_trig(S, z, cs)
    add_force_elements(S, z, v, cs, Q, K, C, force, length, rate, np.bool_(True))
    add_contacts(S, X, z, v, cs, Q, R, K, C, np.bool_(True))
    add_loads(S, z, cs, mags, Q, K, np.bool_(True))
    mass = S.mass
    for i in range(nq):
        R[i] = mass[i] * acc[i] - Q[i]



@jit_ir
def contact_rows(S, X, z, v, R, K, C, Q, cs):
    """The contact pairs' rows of the residual R at z, the values :func:`assemble` gives them,
    without the tangent and the rest of the assembly. Q and ``cs``: work space."""
    body_trig(S, z, cs)
    add_contacts(S, X, z, v, cs, Q, R, K, C, np.bool_(False))


@jit_inner
def applied_forces(S, q, v, mags, Q, cs, force, length, rate):
    """Generalized force Q (nq) of the force elements, body loads and gravity (no contact): the
    part of the assembly an independent formulation shares."""
    for i in range(S.nq):
        Q[i] = 0.0
    K = cs  # not written (no tangent): any 2-D array serves, and a reshape would compile its error path
    body_trig(S, q, cs)
    add_force_elements(S, q, v, cs, Q, K, K, force, length, rate, np.bool_(False))
    add_loads(S, q, cs, mags, Q, K, np.bool_(False))


@jit_ir
def _load_tables(S):
    """The body-load tables: shapes, parameter rows, table points (t, value) and their offsets."""
    return S.ld_shape, S.ld_par, S.ld_tt, S.ld_tv, S.ld_toff


@jit_ir
def load_magnitudes(S, t, mags):
    """Each body load's magnitude at time ``t`` [s] (the mean of the limits at a jump)."""
    shape, par, tt, tv, off = _load_tables(S)
    for k in range(shape.shape[0]):
        mags[k] = load_value(shape[k], par, k, tt, tv, off[k], off[k + 1], t)


@jit_ir
def load_magnitude_limits(S, t, left, right):
    """Each body load's left and right limits at ``t`` [s] (they differ only at a jump)."""
    shape, par, tt, tv, off = _load_tables(S)
    for k in range(shape.shape[0]):
        left[k], right[k] = load_limits(shape[k], par, k, tt, tv, off[k], off[k + 1], t)


@jit_ir
def next_load_jump(S, t0, eps):
    """The first time after ``t0`` [s] where some body load jumps, or inf."""
    shape, par, tt, tv, off = _load_tables(S)
    tj = np.inf
    for k in range(shape.shape[0]):
        t = next_jump(shape[k], par, k, tt, tv, off[k], off[k + 1], t0, np.inf, eps)
        if t >= 0.0 and t < tj:
            tj = t
    return tj


@jit_inner
def load_forces(S, q, mags, Q, cs):
    """Generalized force Q (nq) of the body loads alone at magnitudes ``mags`` (no gravity):
    what the external work integrates."""
    for i in range(S.nq):
        Q[i] = 0.0
    K = cs  # not written (no tangent): any 2-D array serves, and a reshape would compile its error path
    body_trig(S, q, cs)
    body_load_loop(S, q, cs, mags, Q, K, np.bool_(False))



@jit_inner_py
def element_state(S, q, v, cs, force, length, rate):
    """Each force element's tension [N], length [m] and rate [m/s] at a state, no derivatives."""
    S = borrowed(S)  # the caller holds S
    law = S.fe_law
    body = S.fe_body
    pt = S.fe_pt
    par = S.fe_par
    l0 = S.fe_l0
    body_trig(S, q, cs)
    for m in range(law.shape[0]):
        L, Ld = two_point_geometry(q, v, cs, body[m, 0], pt[m, 0], pt[m, 1], body[m, 1], pt[m, 2], pt[m, 3], np.bool_(True))[6:8]
        force[m] = law_force(law[m], par, m, L, Ld, l0[m])[0]
        length[m] = L
        rate[m] = Ld


@jit_ir
def check_contacts(S, z):
    """0 when every contact abscissa lies in its profile's domain; else 1 + side + 2 c for the
    first pair c that left it (side 0: profile i, on the femur; 1: profile j)."""
    iz = S.ct_z
    prof = S.ct_prof
    dom = S.prof_dom
    for c in range(iz.shape[0]):
        if iz[c] < 0:
            continue
        for side in range(2):
            p = prof[c, side]
            s = z[iz[c] + 1 + side]
            if s < dom[p, 0] or s > dom[p, 1]:
                return 1 + side + 2 * c
    return 0


@jit
def strain_energy_history(S, lengths):
    """Total elastic energy [J] of the force elements for each row of ``lengths`` (n, n_force)."""
    S = borrowed(S)  # the caller holds S
    law = S.fe_law
    par = S.fe_par
    l0 = S.fe_l0
    out = np.zeros(lengths.shape[0])
    for k in range(lengths.shape[0]):
        u = 0.0
        for m in range(law.shape[0]):
            u += law_energy(law[m], par, m, lengths[k, m], l0[m])
        out[k] = u
    return out


@jit
def contact_histories(S, Z, V):
    """Each contact pair's gap [m] (> 0 apart; 0 for the rigid law, whose points coincide), the
    energy [J] stored by the compliant ones and the power [W] their damping dissipates, summed,
    for each row of unknowns Z (n, unknowns) and velocities V (n, nq)."""
    S = borrowed(S)  # the caller holds S
    nc = S.ct_law.shape[0]
    gap = np.zeros((Z.shape[0], nc))
    energy = np.zeros(Z.shape[0])
    power = np.zeros(Z.shape[0])
    for k in range(Z.shape[0]):
        for m in range(nc):
            if S.ct_law[m] == ContactLaw.RIGID:
                continue
            g, rate = pair_gap_rate(S, m, Z[k], V[k])
            gap[k, m] = g
            if S.ct_law[m] == ContactLaw.RIGID_UNILATERAL:  # no energy of its own: its impacts' losses are events
                continue
            k_h, e_h = S.ct_par[m, PAR_STIFFNESS], S.ct_par[m, PAR_EXPONENT]
            elastic = elastic_energy(S.ct_law[m], k_h, e_h, S.ct_par[m, PAR_DISSIPATION], -g)
            energy[k] += elastic
            if is_damped(S.ct_law[m]) and g < 0.0:
                # the damping force N - K delta^e times the penetration rate
                power[k] += (Z[k, S.ct_z[m]] - hertz_force(k_h, e_h, -g)[0]) * rate
    return gap, energy, power


@jit
def contact_memory_history(S, Z, V):
    """Each pair's impact memory (:attr:`RunState.ct_mem`) in force at each row of unknowns Z
    (n, unknowns) and velocities V (n, nq): :func:`update_contact_memory` replayed over the rows,
    as the stepper applies it after each accepted step (a sub-step's between rows is not seen)."""
    S = borrowed(S)  # the caller holds S
    X = new_run_state(S)
    out = np.zeros((Z.shape[0], S.ct_law.shape[0]))
    for k in range(Z.shape[0]):
        update_contact_memory(S, X, Z[k], V[k])
        for m in range(S.ct_law.shape[0]):
            out[k, m] = X.ct_mem[m]
    return out


@jit
def elastic_force_history(S, lengths):
    """Each force element's elastic tension [N] (its law at zero lengthening rate) for each row of
    ``lengths`` (n, n_force): the tension minus it is the damping force."""
    S = borrowed(S)  # the caller holds S
    law = S.fe_law
    par = S.fe_par
    l0 = S.fe_l0
    out = np.zeros(lengths.shape)
    for k in range(lengths.shape[0]):
        for m in range(law.shape[0]):
            out[k, m] = law_force(law[m], par, m, lengths[k, m], 0.0, l0[m])[0]
    return out


@jit
def external_work(S, pose, mags, step_work):
    """Cumulative work [J] of the body loads along a coordinate history ``pose`` (n, nq).

    Trapezoidal in the load, dW = (Q_n + Q_n+1)/2 . (q_n+1 - q_n), except where ``step_work``
    holds the work of a step the solver split at a load jump (NaN elsewhere).
    """
    S = borrowed(S)  # the caller holds S
    n = pose.shape[0]
    nq = S.nq
    w = np.zeros(n)
    q0 = np.zeros(nq)
    q1 = np.zeros(nq)
    cs = np.zeros((nq // 3, 2))
    for k in range(n):
        load_forces(S, pose[k], mags[k], q1, cs)  # inlined (a call per row costs ~0.1 us), at one site
        if k > 0:
            dw = 0.0
            for i in range(nq):
                dw += 0.5 * (q0[i] + q1[i]) * (pose[k, i] - pose[k - 1, i])
            w[k] = w[k - 1] + (dw if np.isnan(step_work[k]) else step_work[k])
        for i in range(nq):
            q0[i] = q1[i]
    return w


def kinetic_energy(S: System, V: np.ndarray) -> np.ndarray:
    """Kinetic energy [J] of every body, summed, for each row of velocities V (n, nq)."""
    ke = np.zeros(V.shape[0])
    for b in range(S.nq // 3):
        m, i = S.mass[3 * b], S.mass[3 * b + 2]
        ke = ke + (0.5 * m * (V[:, 3 * b] ** 2 + V[:, 3 * b + 1] ** 2) + 0.5 * i * V[:, 3 * b + 2] ** 2)
    return ke


def damping_dissipation(S: System, time: np.ndarray, LF: np.ndarray, LL: np.ndarray, LR: np.ndarray) -> np.ndarray:
    """Energy [J] dissipated by the force elements' damping up to each row: the trapezoidal
    integral of (F - F_elastic) L' over time (>= 0 and non-decreasing: damping acts only while
    an element lengthens)."""
    power = ((LF - elastic_force_history(S, np.ascontiguousarray(LL))) * LR).sum(axis=1)
    e = np.zeros(power.shape[0])
    if power.shape[0] > 1:
        e[1:] = np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(time))
    return e


def gravity_potential(S: System, Z: np.ndarray) -> np.ndarray:
    """Gravitational potential energy [J], -sum m g . (r - r_start), zero at the first row."""
    u = np.zeros(Z.shape[0])
    for b in range(S.nq // 3):
        u = u - S.mass[3 * b] * (S.grav[0] * (Z[:, 3 * b] - Z[0, 3 * b]) + S.grav[1] * (Z[:, 3 * b + 1] - Z[0, 3 * b + 1]))
    return u
