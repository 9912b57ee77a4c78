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

    @property
    def completed(self) -> bool:
        """Stopped as asked: the end time, the flexion limit or the turning point."""
        return self in (Status.END_TIME, Status.FLEXION_LIMIT, Status.TURNING_POINT)

    @property
    def at_model_limit(self) -> bool:
        """Stopped because a contact point left its profile's declared domain (the model's data
        end there); the rows up to it are valid."""
        return self in (Status.FEMUR_DOMAIN, Status.TIBIA_DOMAIN, Status.TROCHLEA_DOMAIN, Status.PATELLA_DOMAIN)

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
    Status.ROW_LIMIT: "the error-controlled steps needed more rows than a run may hold (10,000,000); the rows computed "
                      "are kept: loosen tol, raise min_step or shorten t_end",
}
