"""Why a run stopped. The compiled stepper returns these codes; the facade explains them."""

from __future__ import annotations

from enum import IntEnum


class Status(IntEnum):
    END_TIME = 0
    FLEXION_LIMIT = 1
    TURNING_POINT = 2
    NEWTON_FAILED = 3
    FEMUR_DOMAIN = 4
    TIBIA_DOMAIN = 5
    CONTACT_TENSION = 6
    NON_FINITE = 7
    SINGULAR = 8
    TROCHLEA_DOMAIN = 9
    PATELLA_DOMAIN = 10
    CONTACT_CHATTER = 11
    ROW_LIMIT = 12
    CONTACT_DOMAIN = 13  #: a contact point left the domain of a profile the knee's names do not name (the pair in the message)

    @property
    def completed(self) -> bool:
        """Stopped as asked: the end time, the flexion limit or the turning point."""
        return self in (Status.END_TIME, Status.FLEXION_LIMIT, Status.TURNING_POINT)

    @property
    def at_model_limit(self) -> bool:
        """Stopped because a contact point left its profile's declared domain (the model's data
        end there); the rows up to it are valid."""
        return self in (Status.FEMUR_DOMAIN, Status.TIBIA_DOMAIN, Status.TROCHLEA_DOMAIN, Status.PATELLA_DOMAIN,
                        Status.CONTACT_DOMAIN)

    @property
    def is_error(self) -> bool:
        """A numerical failure, or contact tension when unilateral contact was asked for."""
        return not (self.completed or self.at_model_limit)


DESCRIPTION = {
    Status.END_TIME: "reached the end time",
    Status.FLEXION_LIMIT: "reached the flexion limit",
    Status.TURNING_POINT: "reached the turning point (the extension reversed)",
    Status.NEWTON_FAILED: "Newton-Raphson did not converge",
    Status.FEMUR_DOMAIN: "the femoral contact point left the femoral profile's domain",
    Status.TIBIA_DOMAIN: "the tibial contact point left the tibial profile's domain",
    Status.TROCHLEA_DOMAIN: "the patellofemoral contact point left the trochlea's domain",
    Status.PATELLA_DOMAIN: "the patellar contact point left the patellar profile's domain",
    Status.CONTACT_TENSION: "the contact would have to pull (N < 0) and unilateral contact was requested",
    Status.NON_FINITE: "the solution became non-finite",
    Status.SINGULAR: "the Newton matrix became singular",
    Status.CONTACT_CHATTER: "a rigid-unilateral contact lifted off and struck again more often than a step can hold (chatter)",
    Status.CONTACT_DOMAIN: "a contact point left its profile's domain",
    Status.ROW_LIMIT: "the error-controlled steps needed more rows than a run may hold (10,000,000); the rows computed "
                      "are kept: loosen tol, raise min_step or shorten t_end",
}


# The codes as plain ints, for the compiled steppers (a tuple's code must be one integer type).
# A contact point leaving its profile's domain is reported by the kernels as CONTACT_DOMAIN, its
# info 2 c + side (pair c; side 0: its femoral profile, 1: the other); the facade names the
# status and the message from the model's elements (kneedyn.simulate.domain_exit).
END = int(Status.END_TIME)
FLEX = int(Status.FLEXION_LIMIT)
TURN = int(Status.TURNING_POINT)
NEWTON = int(Status.NEWTON_FAILED)
DOMAIN = int(Status.CONTACT_DOMAIN)
TENSION = int(Status.CONTACT_TENSION)
NONFINITE = int(Status.NON_FINITE)
SINGULAR = int(Status.SINGULAR)
CHATTER = int(Status.CONTACT_CHATTER)
