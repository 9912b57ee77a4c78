"""The element registry of the tests: one case per ligament law, contact law, body-load kind,
gravity and a second moving body (cf. diffrax's test helpers). ``CASES[name](model)`` gives
plain :class:`kneedyn.model.assembly.Elements`; unit tests check their tangents and initial
states, integration tests their energy balance, order and rest. A new law or kind needs a case
here (``tests/unit/test_assembly.py::test_every_registered_kind_has_a_case`` says so)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from kneedyn.model.assembly import Body, ForceElement
from kneedyn.model.contact import ContactLaw
from kneedyn.model.ligaments import LigamentLaw
from kneedyn.model.loads import BodyLoad, BodyLoadKind, RectangularPulse, ZeroLoad, paper_force, paper_moment


#: parameters that make each law's case a knee (stiffness in the law's own unit, damping on)
LAW_PARAMETERS = {
    LigamentLaw.QUADRATIC: {},
    LigamentLaw.BLANKEVOORT1991: {"stiffness": 5000.0, "damping": 5.0, "transition_strain": 0.06},
}


def paper_elements(model, law=LigamentLaw.QUADRATIC):
    ligs = tuple(dataclasses.replace(l, law=law, **LAW_PARAMETERS[law]) for l in model.ligaments)
    return model.replace(ligaments=ligs).elements((paper_force(RectangularPulse(60.0, 0.05)), paper_moment(ZeroLoad())))


def with_loads(model):
    el = paper_elements(model)
    extra = (BodyLoad("F_tt", RectangularPulse(25.0, 0.05), BodyLoadKind.FORCE, 0, (0.6, -0.8), (0.01, 0.15)),
             BodyLoad("M_x", RectangularPulse(3.0, 0.05), BodyLoadKind.MOMENT, 0, (-1.0, 0.0)),
             BodyLoad("F_line", RectangularPulse(30.0, 0.05), BodyLoadKind.LINE, 0, point=(0.02, 0.17), femur=(0.08, 0.06)))
    return dataclasses.replace(el, loads=el.loads + extra)


def with_gravity(model):
    return dataclasses.replace(paper_elements(model), gravity=(-4.0, -8.9))


def two_bodies(model):
    """The knee plus a second free body held by two tension elements (one to the tibia, one to
    the femur): a two-body system with elements between two moving bodies."""
    el = paper_elements(model)
    x0, y0, a = el.bodies[0].pose
    patella = Body("patella", 0.1, 2e-5, (0.03, 0.02, 1.2), ("px", "py", "pa"), ("vpx", "vpy", "vpa"))
    tendon = ForceElement("PT", LigamentLaw.QUADRATIC, (3e7,), 1, (0.0, -0.02), 0, (0.03, 0.17), distance(
        (0.03, 0.02, 1.2), (0.0, -0.02), (x0, y0, a), (0.03, 0.17)))
    quad = ForceElement("QT", LigamentLaw.QUADRATIC, (2e7,), 1, (0.0, 0.02), -1, (0.02, 0.1), distance(
        (0.03, 0.02, 1.2), (0.0, 0.02), (0.0, 0.0, 0.0), (0.02, 0.1)))
    return dataclasses.replace(el, bodies=el.bodies + (patella,), forces=el.forces + (tendon, quad))


def distance(pose_a, pa, pose_b, pb):
    def world(pose, p):
        x, y, t = pose
        return np.array([x + math.cos(t) * p[0] - math.sin(t) * p[1], y + math.sin(t) * p[0] + math.cos(t) * p[1]])
    return float(np.linalg.norm(world(pose_a, pa) - world(pose_b, pb)))


def hertz_contact(model):
    """The paper's knee with a compliant Hertz contact (K = 1e9 N/m^1.5): the profiles overlap
    by about 0.1 mm under the pulse."""
    from kneedyn.model.contact import ContactLaw, TibiofemoralContact

    m = model.replace(contact=TibiofemoralContact(ContactLaw.HERTZ, 1e9, 1.5))
    return paper_elements(m)


#: the end [s] of the window where a case's motion is smooth enough for the order test: the Hertz
#: contact lets go at t = 0.0368 s and meets again (an impact, where the force's derivatives
#: jump and no fixed-step method keeps its order); the others are smooth to 0.08 s
ORDER_WINDOW = {"contact-hertz": 0.032, "contact-hunt-crossley": 0.032}

def hunt_crossley_contact(model):
    """Hertz with Hunt-Crossley damping (c = 0.5 s/m): the contact's force depends on its rate."""
    from kneedyn.model.contact import ContactLaw, TibiofemoralContact

    m = model.replace(contact=TibiofemoralContact(ContactLaw.HUNT_CROSSLEY, 1e9, 1.5, 0.5))
    return paper_elements(m)


def kelvin_voigt_contact(model):
    """A linear spring-dashpot penalty (K = 1e7 N/m, c = 200 N s/m): N = K delta + c delta', never
    pulling; about 0.1 mm of penetration under the pulse, a damping ratio near 0.02."""
    from kneedyn.model.contact import TibiofemoralContact

    return paper_elements(model.replace(contact=TibiofemoralContact(ContactLaw.KELVIN_VOIGT, 1e7, damping=200.0)))


def restitution_contact(law):
    """A restitution law (e = 0.7): its damping starts at the first impact after a lift-off."""
    from kneedyn.model.contact import TibiofemoralContact

    def make(model):
        return paper_elements(model.replace(contact=TibiofemoralContact(law, 1e9, 1.5, restitution=0.7)))
    return make


#: the rigid motion of the femur frame in :func:`framed_femur`: origin [m], angle [rad]
FRAME = (0.013, -0.021, 0.3)


def _to_frame_parent(p):
    """A point of the femur frame in the frame's parent (x = o + R(phi) p)."""
    ox, oy, phi = FRAME
    c, s = math.cos(phi), math.sin(phi)
    return (ox + c * p[0] - s * p[1], oy + s * p[0] + c * p[1])


def framed_femur(model):
    """The paper's knee seen from a frame rotated and shifted against the femur's: the femoral
    profile gets a frame of its own (:data:`FRAME`), the femoral attachments and the tibia's
    pose move with it. The same motion, in other coordinates, through the framed-contact path."""
    el = paper_elements(model)
    fem = dataclasses.replace(el.profiles[0], frame=FRAME)
    x0, y0, a = el.bodies[0].pose
    body = dataclasses.replace(el.bodies[0], pose=(*_to_frame_parent((x0, y0)), a + FRAME[2]))
    forces = tuple(dataclasses.replace(f, point_b=_to_frame_parent(f.point_b)) for f in el.forces)
    return dataclasses.replace(el, bodies=(body,), profiles=(fem, *el.profiles[1:]), forces=forces)


def patella(model):
    """The three-body knee (the knee-with-patella preset's patella on the paper's knee), softened
    (tendon 9e3 N, contact 5e6 N/m^1.5, a 0.1 kg patella) so that dt = 4e-4 s resolves its modes for
    the order test, driven by a smooth quadriceps pulse: a second body on a framed, compliant,
    damped contact, a tendon between two moving bodies and a line load on the second body."""
    from kneedyn import load_preset
    from kneedyn.model.contact import TibiofemoralContact
    from kneedyn.model.loads import ExpSinePulse

    p = load_preset("knee-with-patella").patella
    p = dataclasses.replace(p, mass=0.1, inertia=4e-5, tendon=dataclasses.replace(p.tendon, stiffness=9e3, damping=27.0),
                            contact=TibiofemoralContact(ContactLaw.HUNT_CROSSLEY, 5e6, 1.5, 1.0))
    m = model.replace(patella=p)
    return m.elements((paper_force(ZeroLoad()), paper_moment(ZeroLoad()), m.quadriceps(ExpSinePulse(200.0, 0.1))))


def foundation_contact(law):
    """An elastic-foundation cartilage layer (E = 10 MPa, nu = 0.45, h = 3 mm, w = 0.04 m): the
    linear layer is Hertz with K = 2.07e8 N/m^1.5, the log layer stiffens as it is crushed."""
    from kneedyn.model.contact import TibiofemoralContact

    def make(model):
        return paper_elements(model.replace(contact=TibiofemoralContact(law, modulus=10e6, poisson=0.45, thickness=0.003,
                                                                        width=0.04)))
    return make


def unilateral_contact(model):
    """The paper's knee with the rigid contact made unilateral (plastic impacts, e = 0): the tibia
    lifts off at 0.0358 s, where the bilateral contact begins to pull, and strikes at 0.0590 s."""
    from kneedyn.model.contact import TibiofemoralContact

    return paper_elements(model.replace(contact=TibiofemoralContact(ContactLaw.RIGID_UNILATERAL, restitution=0.0)))


CASES = {"paper": paper_elements, "framed-femur": framed_femur, "patella": patella, "loads": with_loads, "gravity": with_gravity, "two-bodies": two_bodies,
         "contact-hertz": hertz_contact, "contact-hunt-crossley": hunt_crossley_contact}
CASES.update({f"law-{law.key}": (lambda m, law=law: paper_elements(m, law)) for law in LigamentLaw})
CASES.update({f"contact-{law.key}": restitution_contact(law) for law in (ContactLaw.LANKARANI_NIKRAVESH, ContactLaw.FLORES)})
ORDER_WINDOW.update({f"contact-{law.key}": 0.032 for law in (ContactLaw.LANKARANI_NIKRAVESH, ContactLaw.FLORES)})
CASES.update({f"contact-{law.key}": foundation_contact(law)
              for law in (ContactLaw.ELASTIC_FOUNDATION, ContactLaw.ELASTIC_FOUNDATION_LOG)})
ORDER_WINDOW.update({f"contact-{law.key}": 0.032 for law in (ContactLaw.ELASTIC_FOUNDATION, ContactLaw.ELASTIC_FOUNDATION_LOG)})
CASES["contact-rigid-unilateral"] = unilateral_contact
CASES["contact-kelvin-voigt"] = kelvin_voigt_contact
ORDER_WINDOW["contact-kelvin-voigt"] = 0.032
ORDER_WINDOW["contact-rigid-unilateral"] = 0.032
