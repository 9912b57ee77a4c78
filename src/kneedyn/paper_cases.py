"""The load cases of the paper's Figs. 3-7 and their ids, shared by the studies and the plots.

A case id is ``<shape>-<amplitude>N-<duration>s`` with the shape's registry key
(:class:`kneedyn.model.loads.LoadShape`): ``rect-60N-0.05s``, ``expsine-180N-0.05s``.
"""

from __future__ import annotations

from .model.loads import Load, LoadShape, pulse

RECT = LoadShape.RECT.key
EXPSINE = LoadShape.EXPSINE.key
PAPER_SHAPES = (RECT, EXPSINE)  #: the paper's two pulse shapes (eq. 24, 25)
AMPLITUDES = (20.0, 60.0, 100.0, 140.0, 180.0)  #: N, Figs. 5c-d
DURATIONS = (0.05, 0.10, 0.15)  #: s, Figs. 4, 5a-b


def case_id(shape: str, amplitude: float, duration: float) -> str:
    return f"{shape}-{amplitude:g}N-{duration:g}s"


def paper_cases() -> dict[str, Load]:
    """Every load case the paper reports (Figs. 3-7), keyed by :func:`case_id`."""
    cases: dict[str, Load] = {}
    for shape in PAPER_SHAPES:
        for dur in DURATIONS:
            cases[case_id(shape, 60.0, dur)] = pulse(shape, 60.0, dur)
        for amp in AMPLITUDES:
            cases[case_id(shape, amp, 0.05)] = pulse(shape, amp, 0.05)
    cases[case_id(RECT, 20.0, 0.15)] = pulse(RECT, 20.0, 0.15)  # Fig. 7a
    cases[case_id(EXPSINE, 100.0, 0.15)] = pulse(EXPSINE, 100.0, 0.15)  # Fig. 7b
    return cases
