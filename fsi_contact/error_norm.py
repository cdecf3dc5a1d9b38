"""The size of a step's local error estimate, field by field: the norm the adaptive time
stepper compares with 1, and Newton's error-based stopping test."""

from __future__ import annotations

import math

import numpy as np
from mpi4py import MPI


class ErrorNorm:
    """The size of a local error estimate, field by field (velocity, displacement,
    pressure, contact pressure): the RMS of the error over the field's dofs against
    rtol times the RMS of the field plus the field's own absolute tolerance, in its own
    units. Norm-wise, not dof by dof: a vibration that is small next to the field as a
    whole does not set the step. The norm is the largest over the fields (pass <= 1), so a
    field with few dofs (the contact nodes) is not drowned by the others."""

    def __init__(self, problem, tc, log):
        self.problem = problem
        self.comm = problem.comm
        self.rtol = tc.rtol
        sc = problem.scene.scales(problem.cfg)
        # sizes below which a field's values are noise, as fractions of the scene's scales
        reference = {"velocity": 1e-2 * sc.velocity, "displacement": 1e-3 * sc.length,
                     "pressure": 1e-2 * sc.stress, "contact_pressure": 1e-2 * sc.stress}

        def tolerance(name):
            given = getattr(tc.atol, name)
            return given if given is not None else tc.rtol * reference[name]

        contact = ["contact_pressure"] if problem.contact else []
        self.dofs = problem.error_dofs()
        self.atol = {name: tolerance(name) for name in [*self.dofs, *contact]}
        # Newton's test looks at every free dof of every field, the pressure too
        self.newton_dofs = problem.error_dofs(every_dof=True)
        self.newton_atol = {name: tolerance(name) for name in [*self.newton_dofs, *contact]}
        if tc.atol.pressure is None:
            # the pressure of incompressible flow is an index-2 algebraic variable: its
            # predictor difference follows every acceleration of the structure, not the
            # time error of a state (IDA leaves such variables out too); opt in with a value
            self.atol["pressure"] = None
        if tc.adaptive:
            log("adaptive BDF (orders 1-" f"{tc.max_order}), rtol {tc.rtol:g}, atol "
                + ", ".join(f"{n} {a:.3g} {UNITS[n]}" for n, a in self.atol.items()
                            if a is not None))

    def correction(self, dx, x) -> float:
        """The size of a Newton correction dx at the iterate x (local arrays, ghosts
        included) in the same norm, over every free dof of every field (the pressure, the
        structure's velocity and the fluid mesh too: an iterate must converge in all of
        them); infinite while a contact node still opens or closes
        (the contraction of an active-set change says nothing about the error left)."""
        # x - (-dx) is the iterate before: the contact pressures of both iterates compared
        return self._norm(-dx, x, x, False, self.newton_atol, self.newton_dofs,
                          switches_count=True)[0]

    def __call__(self, e, y, y_ref, first):
        return self._norm(e, y, y_ref, first, self.atol, self.dofs)

    def _norm(self, e, y, y_ref, first, atol, field_dofs, switches_count=False):
        names, sums = [], []       # per field: sum e^2, sum y^2, sum y_ref^2, count
        for name, dofs in field_dofs.items():
            if name == "pressure" and (first or atol[name] is None):
                continue        # algebraic (first: its start value is not a state)
            names.append(name)
            e_f, y_f = e[dofs], y[dofs]
            y_ref_f = y_f if y_ref is y else y_ref[dofs]
            sums += [e_f @ e_f, y_f @ y_f, y_ref_f @ y_ref_f, dofs.size]
        contact = self.problem.contact
        if contact is not None and not first:
            (p_new, g_new), (p_low, g_low) = (contact.pressures_of(y, gaps=True),
                                              contact.pressures_of(y - e, gaps=True))
            names.append("contact_pressure")
            sums += [float((p_new - p_low) @ (p_new - p_low)), float(p_new @ p_new),
                     float(p_low @ p_low), p_new.size]
            if switches_count and self.comm.allreduce(      # a node closed or opened
                    int(np.count_nonzero((g_new < 0) != (g_low < 0))), op=MPI.SUM):
                return math.inf, "contact_pressure"
        sums = np.array(sums, dtype=float)
        totals = np.empty_like(sums)            # buffer reduction: no pickling (30 us a call)
        self.comm.Allreduce(sums, totals, op=MPI.SUM)
        totals = totals.reshape(-1, 4)
        count = np.maximum(totals[:, 3], 1.0)
        rms_e = np.sqrt(totals[:, 0] / count)
        rms_y = np.sqrt(np.maximum(totals[:, 1], totals[:, 2]) / count)
        norms = rms_e / (self.rtol * rms_y + np.array([atol[n] for n in names]))
        worst = int(np.argmax(norms))
        return float(norms[worst]), names[worst]


UNITS = {"velocity": "m/s", "displacement": "m", "pressure": "Pa", "contact_pressure": "Pa"}
