"""Variable-step, variable-order BDF (orders 1 to 4), in the style of IDA/DASSL. Pure numpy.

The monolithic system is first order in time (d' = v in the structure, w = d' for the mesh),
so one BDF formula serves every field: with the new time t_{n+1} and past times t_n, t_{n-1},
..., the derivative at t_{n+1} is y' ~ sum_j alpha_j y_{n+1-j}, the derivative of the
polynomial through the k + 1 points (order k).

What lives here (each piece tested on ODEs with known solutions, tests/test_timestepping.py):
- `History`: the accepted states and their times, newest first, in one object, so that a
  rejected step, an order change or a restart cannot put states and times out of step;
- the predictor (the polynomial through k + 1 past states, extrapolated) and the local error
  estimate of order q from the divided differences of the new state and the past ones;
- `Stepper`: proposes each trial step (time, order, coefficients, predictor), judges the
  solved state (error test, order selection, PI step-size control with the zero-stability
  limits of each order) and lands on output times without sliver steps. Fixed-step runs use
  the same object with the error test switched off.
Why hand-written and not PETSc's TSBDF: docs/time-stepping.md.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

MAX_ORDER = 4

# Largest step growth h_{n+1} / h_n at each order. On a geometric grid (constant ratio w) the
# variable-step BDF-k recursion is zero-stable for w < 1 + sqrt(2) (k = 2, Grigorieff 1983),
# w < 1.618 (k = 3) and w < 1.281 (k = 4); these caps keep its extraneous roots below 0.8
# (test_step_ratio_caps_keep_each_order_zero_stable). Order 1 has no such limit; 2 is a
# growth limit for accuracy.
MAX_RATIO = {1: 2.0, 2: 2.0, 3: 1.4, 4: 1.15}
MIN_RATIO = 0.2          # largest cut after a rejected step (0.1 after repeated failures)
SAFETY = 0.9             # aim the error at SAFETY^(k+1) of the tolerance (the plain rule;
                         # the PI rule settles where SAFETY err^(-0.3/(k+1)) = 1: err 0.35
                         # at k = 2, as measured on the damped scene: 0.3-0.4)
PROJECTION_STEP = 1e-8   # of the end time: the first, projecting step of an adaptive run
CREEP_ATTEMPTS = 200     # fixed steps: this many attempts not advancing one dt: creeping


def bdf_coefficients(times: Sequence[float]) -> np.ndarray:
    """alpha_j with y'(times[0]) ~ sum_j alpha_j y(times[j]); times[0] is the new time.

    Exact for polynomials of degree len(times) - 1 (the BDF of order len(times) - 1).
    """
    t = np.asarray(times, dtype=float)
    k = t.size - 1
    if k < 1 or k > MAX_ORDER + 1:
        raise ValueError(f"BDF order must be 1..{MAX_ORDER}, got {k}")
    if np.any(np.diff(t) >= 0):
        raise ValueError("times must be strictly decreasing (new time first)")
    alpha = np.empty(k + 1)
    alpha[0] = np.sum(1.0 / (t[0] - t[1:]))
    for j in range(1, k + 1):
        others = np.delete(np.arange(k + 1), j)
        num = np.prod(t[0] - t[others[others != 0]])
        den = np.prod(t[j] - t[others])
        alpha[j] = num / den
    return alpha


def extrapolation_weights(times_past: Sequence[float], t_new: float) -> np.ndarray:
    """beta_j with y(t_new) ~ sum_j beta_j y(times_past[j]): the predictor (Lagrange)."""
    t = np.asarray(times_past, dtype=float)
    beta = np.ones(t.size)
    for j in range(t.size):
        for m in range(t.size):
            if m != j:
                beta[j] *= (t_new - t[m]) / (t[j] - t[m])
    return beta


def error_constant(times: Sequence[float], q: int) -> float:
    """c with LTE_q ~ c * y[t_0, ..., t_{q+1}] (the divided difference of order q + 1).

    The BDF-q derivative through t_0..t_q misses y^(q+1)/(q+1)! prod_{j=1..q} (t_0 - t_j);
    Newton divides that by alpha_0 = sum_{j=1..q} 1 / (t_0 - t_j) to turn it into an error in
    y (the usual local-error model of IDA and DASSL)."""
    t = np.asarray(times[: q + 1], dtype=float)
    gaps = t[0] - t[1:]
    return float(np.prod(gaps) / np.sum(1.0 / gaps))


def divided_differences(times: Sequence[float], values: Sequence[np.ndarray],
                        m: int) -> list[np.ndarray]:
    """[y[t_0], y[t_0, t_1], ..., y[t_0..t_m]] (Newton's table, top diagonal)."""
    c = [np.array(values[i], dtype=float, copy=True) for i in range(m + 1)]
    for level in range(1, m + 1):
        for i in range(m, level - 1, -1):
            c[i] = (c[i] - c[i - 1]) / (times[i] - times[i - level])
    return c


class History:
    """Accepted states with their times, newest first (at most MAX_ORDER + 1 kept: enough for
    the order-4 predictor and every error estimate the controller uses)."""

    KEEP = MAX_ORDER + 1

    def __init__(self, t0: float, y0: np.ndarray):
        self.times: list[float] = [float(t0)]
        self.states: list[np.ndarray] = [np.array(y0, dtype=float, copy=True)]

    def __len__(self) -> int:
        return len(self.times)

    def push(self, t: float, y: np.ndarray) -> None:
        if t <= self.times[0]:
            raise ValueError(f"history: t = {t} is not after {self.times[0]}")
        self.times.insert(0, float(t))
        self.states.insert(0, np.array(y, dtype=float, copy=True))
        del self.times[self.KEEP:], self.states[self.KEEP:]

    def predict(self, t_new: float, q: int) -> np.ndarray:
        """The polynomial through the q + 1 newest states (fewer if not yet there) at t_new."""
        n = min(q + 1, len(self))
        beta = extrapolation_weights(self.times[:n], t_new)
        return sum(b * y for b, y in zip(beta, self.states[:n], strict=True))

    def past_sum(self, alpha: np.ndarray) -> np.ndarray:
        """sum_{j >= 1} alpha_j y_{n+1-j}: the part of the BDF derivative known before a step."""
        return sum(a * y for a, y in zip(alpha[1:], self.states, strict=False))

    def error_estimates(self, t_new: float, y_new: np.ndarray,
                        orders: Sequence[int]) -> dict[int, np.ndarray]:
        """Local error estimates LTE_q of the step to t_new, for each q the history allows
        (q + 2 points: the new one and q + 1 past ones)."""
        usable = [q for q in orders if 1 <= q <= len(self) - 1]
        if not usable:
            return {}
        times = [t_new, *self.times]
        dd = divided_differences(times, [y_new, *self.states], max(usable) + 1)
        return {q: error_constant(times, q) * dd[q + 1] for q in usable}


# ----------------------------------------------------------------------------------------
# the stepper


@dataclass(frozen=True)
class StepperSettings:
    adaptive: bool
    order: int                    # fixed: the order (reached once history allows); adaptive: max
    dt: float                     # fixed step, or the first step when adaptive
    dt_min: float = 0.0
    dt_max: float = math.inf
    max_retries: int = 6          # fixed steps: halvings after a failed solve
    max_failures: int = 12        # adaptive: consecutive failed attempts before giving up
    scheme: str = "bdf"           # bdf | generalized_alpha
    rho_inf: float = 0.5          # generalized-alpha: the amplification at dt -> infinity


@dataclass
class Trial:
    """One attempt at a step: everything the nonlinear solve needs. The residual is taken
    with the derivative alpha[0] y + past, at the state weight y + (1 - weight) previous
    and the loads of t_eval, for the new state y (BDF: weight 1, t_eval t;
    generalized-alpha: alpha_f, y_n and t_n + alpha_f h)."""

    t: float                      # the new time
    h: float
    order: int
    alpha: np.ndarray             # BDF coefficients, alpha[0] for the unknown
    past: np.ndarray              # sum_{j >= 1} alpha_j y_{n+1-j}
    guess: np.ndarray             # the predictor
    weight: float = 1.0           # of the new state in the state the residual is taken at
    previous: np.ndarray | None = None   # the state before the step (weight < 1)
    t_eval: float | None = None   # the time of the loads in the residual (None: t)


@dataclass
class Verdict:
    accepted: bool
    error: float                  # weighted norm of the local error estimate (pass <= 1)
    field: str                    # the field that set it
    reason: str = ""              # why a step was rejected
    orders: dict[int, float] = field(default_factory=dict)   # error norm at each order tried


class StepFailure(Exception):
    """The stepper cannot go on (step size collapse, too many failures)."""


# norm(error_vector, y_new, y_reference, first_step) -> (weighted norm, name of the field)
Norm = Callable[[np.ndarray, np.ndarray, np.ndarray, bool], tuple[float, str]]


class Stepper:
    """Proposes trial steps and judges them. Use:

        trial = stepper.trial()                 # time, order, alpha, past, guess
        ... solve ...; on a failed solve: stepper.solve_failed(reason); continue
        verdict = stepper.judge(trial, y)       # accepts (pushes y) or rejects
    """

    def __init__(self, settings: StepperSettings, t0: float, y0: np.ndarray,
                 targets: Sequence[float], norm: Norm, algebraic: np.ndarray | None = None):
        self.s = settings
        self.history = History(t0, y0)
        self.targets = np.asarray(sorted(targets), dtype=float)
        self.norm = norm
        self.h = min(settings.dt, settings.dt_max)   # the step the controller wants next
        self.order = 1 if settings.adaptive else settings.order
        self.last_order = 0
        self.steps_at_order = 0
        self.failures = 0                              # consecutive failed attempts
        self.previous_error: float | None = None       # PI memory
        self.no_growth = False                         # after a rejection, no increase next
        self.projecting = settings.adaptive            # the first step makes y0 consistent
        self.remapping = False                         # ... or moves the mesh (restart())
        self.algebraic = algebraic                     # entries with no time derivative
        self.creep_mark = t0                           # fixed steps: attempts since the run
        self.creep_attempts = 0                        # last advanced a whole dt (creep_note)
        self.creep_noted = False

    @property
    def t(self) -> float:
        return self.history.times[0]

    def done(self, end: float) -> bool:
        return self.t >= end - 1e-12 * max(1.0, abs(end))

    # ------------------------------------------------------------------ proposing
    def _order_now(self) -> int:
        """The order the next step can use: at most one past state per order."""
        return max(1, min(self.order, len(self.history)))

    def _landed(self, h: float) -> float:
        """h adjusted so that the steps to the next output time are equal and land on it:
        n = ceil(remaining / h) steps of remaining / n (never a sliver step)."""
        ahead = self.targets[self.targets > self.t + 1e-12 * max(1.0, abs(self.t))]
        if ahead.size == 0:
            return h
        remaining = ahead[0] - self.t
        n = max(1, math.ceil(remaining / h - 1e-6))
        return remaining / n

    def trial(self) -> Trial:
        k = self._order_now()
        h = self._landed(self.h)
        if self.projecting and not self.remapping:
            h = min(h, PROJECTION_STEP * max(1.0, self.targets[-1] if self.targets.size
                                             else 1.0))
        t_new = self.t + h
        ahead = self.targets[self.targets > self.t]
        if ahead.size and abs(t_new - ahead[0]) < 1e-9 * max(1.0, abs(ahead[0])):
            t_new = float(ahead[0])        # land exactly, whatever the rounding
        hist = self.history
        alpha = bdf_coefficients([t_new, *hist.times[:k]])
        return Trial(t_new, t_new - self.t, k, alpha, hist.past_sum(alpha),
                     hist.predict(t_new, k))

    # ------------------------------------------------------------------ judging
    def judge(self, trial: Trial, y: np.ndarray) -> Verdict:
        hist = self.history
        if self.projecting:
            # the initial state need not be consistent (an inflow or a load switched on at
            # t = 0 on fluid at rest): a tiny first BDF1 step projects it, then the
            # history restarts from there (after a remapping step too: see restart())
            self.projecting = self.remapping = False
            self.failures = 0
            start = np.array(y, dtype=float, copy=True)
            if self.algebraic is not None:
                # their projected values carry the start's impulse (an inflow switched on
                # at once gives a pressure ~ 1/dt): no guess for the next step
                start[self.algebraic] = 0.0
            self.history = History(trial.t, start)
            return Verdict(True, math.nan, "", orders={})
        first = len(hist) == 1
        k = trial.order
        y_ref = hist.states[0]
        if first:
            # one past state: no error model yet; the change of the first step must stay
            # within the tolerance (as IDA picks its first step from |h y'|)
            err, name = self.norm(y - y_ref, y, y_ref, True)
            errors = {0: err}
        else:
            candidates = (k - 1, k, k + 1) if self.s.adaptive else (min(k, len(hist) - 1),)
            orders = [q for q in candidates if 1 <= q <= MAX_ORDER]
            estimates = hist.error_estimates(trial.t, y, orders)
            errors, names = {}, {}
            for q, e in estimates.items():
                errors[q], names[q] = self.norm(e, y, y_ref, False)
            q_used = k if k in errors else max(errors)   # startup: the best estimate there is
            err, name = errors[q_used], names[q_used]

        if not self.s.adaptive:
            self._accept(trial, y)
            self._count_attempt()
            self.h = min(self.s.dt, 2.0 * trial.h) if self.failures == 0 else trial.h
            self.failures = 0
            return Verdict(True, err, name, orders=errors)

        if err > 1.0:
            self._reject_error(trial, err, errors)
            return Verdict(False, err, name, reason="error", orders=errors)
        self._accept(trial, y)
        self._propose(trial, err, errors, first)
        return Verdict(True, err, name, orders=errors)

    def _accept(self, trial: Trial, y: np.ndarray) -> None:
        self.history.push(trial.t, y)
        same = trial.order == self.last_order
        self.steps_at_order = self.steps_at_order + 1 if same else 1
        self.last_order = trial.order

    def _propose(self, trial: Trial, err: float, errors: dict[int, float], first: bool) -> None:
        """Next order and step after an accepted step: the order whose estimate allows the
        largest step (a higher one only with a clear gain), then a PI controller on it."""
        k, h = trial.order, trial.h
        if first:
            new_k, ratio = 1, SAFETY / max(err, 1e-10)   # the change grows like h
        else:
            # the order whose error estimate allows the largest step (the caps only limit
            # how fast the step may grow there); a higher order only with a clear gain and
            # after k + 1 steps at k (before that its estimate is not to be trusted)
            gain = {q: self._i_ratio(e, q) for q, e in errors.items()}
            new_k = k
            if k - 1 in gain and gain[k - 1] >= gain.get(k, 0.0):
                new_k = k - 1
            elif (k + 1 in gain and k + 1 <= self.s.order and self.steps_at_order >= k + 1
                  and gain[k + 1] > 1.2 * gain.get(k, 0.0)):
                new_k = k + 1
            if new_k == k and k in gain and self.previous_error is not None:
                ratio = self._pi_ratio(err, self.previous_error, k)
            else:
                ratio = gain.get(new_k, self._i_ratio(err, k))
        cap = MAX_RATIO[new_k]
        ratio = min(ratio, cap)
        if self.no_growth:
            ratio = min(ratio, 1.0)
        ratio = max(ratio, 0.5)
        self.order = new_k
        self.previous_error = err
        self.no_growth = False
        self.failures = 0
        self.h = min(h * ratio, self.s.dt_max)

    @staticmethod
    def _i_ratio(err: float, q: int) -> float:
        return SAFETY * max(err, 1e-10) ** (-1.0 / (q + 1))

    @staticmethod
    def _pi_ratio(err: float, err_previous: float, q: int) -> float:
        """Gustafsson's PI controller (Hairer & Wanner II, IV.8): smoother step sequences
        than the plain error-per-step rule, hence fewer rejections."""
        err = max(err, 1e-10)
        return SAFETY * err ** (-0.7 / (q + 1)) * max(err_previous, 1e-10) ** (0.4 / (q + 1))

    def _reject_error(self, trial: Trial, err: float, errors: dict[int, float]) -> None:
        """A step whose error estimate is too large: cut it (and the order, after repeated
        failures or when the lower order would do better), never below dt_min."""
        self.failures += 1
        k = trial.order
        new_k = k
        if k - 1 in errors and errors[k - 1] <= err:
            new_k = k - 1
        if self.failures >= 3:
            new_k = 1
        floor = 0.1 if self.failures >= 2 else MIN_RATIO
        if 0 in errors:                       # the first step: its change grows like h
            ratio = SAFETY / err
        else:
            q = new_k if new_k in errors else k
            ratio = self._i_ratio(errors.get(q, err), q)
        ratio = min(0.9, max(floor, ratio))
        self._cut(trial.h * ratio, new_k, f"error estimate {err:.3g} > 1")

    def solve_failed(self, trial: Trial, why: str) -> None:
        """The nonlinear solve failed: retry the step smaller (the state is the caller's to
        restore). Fixed steps halve; adaptive steps shrink to a quarter."""
        self.failures += 1
        if not self.s.adaptive:
            if self.failures > self.s.max_retries:
                raise StepFailure(f"{why}; no success after {self.s.max_retries} halvings of dt")
            self._count_attempt()
            self.h = trial.h / 2
            return
        self._cut(trial.h * 0.25, 1 if self.failures >= 3 else trial.order, why)

    def _count_attempt(self) -> None:
        """Fixed steps: one more attempt since the run last advanced a whole dt."""
        if self.t >= self.creep_mark + self.s.dt * (1 - 1e-9):
            self.creep_mark, self.creep_attempts, self.creep_noted = self.t, 0, False
        self.creep_attempts += 1

    def creep_note(self) -> str | None:
        """Once per dt that takes more than CREEP_ATTEMPTS attempts (fixed steps): what to
        tell the user. A run whose solves keep failing (each failure halves, each success
        keeps or doubles) can creep on at 1/100-1/1000 of dt for as long as it is let;
        a start from rest that needs steps of dt/70 for a while is sound, so this is said,
        not a stop."""
        if self.creep_noted or self.creep_attempts <= CREEP_ATTEMPTS:
            return None
        self.creep_noted = True
        return (f"note: {self.creep_attempts} attempts since t = {self.creep_mark:.6g} s have "
                f"advanced {self.t - self.creep_mark:.3g} s, less than one time.dt = "
                f"{self.s.dt:g} s: the solves keep failing at a small fraction of dt (a model "
                "past what its mesh and loads allow, or a dt far too long here: a shorter "
                "time.dt, or time.adaptive: true)")

    def _cut(self, h: float, order: int, why: str) -> None:
        if self.failures > self.s.max_failures:
            raise StepFailure(f"{why}; {self.failures} failed attempts in a row at "
                              f"t = {self.t:.6g} s")
        if h < self.s.dt_min:
            raise StepFailure(f"{why}; the step would fall below time.dt_min = "
                              f"{self.s.dt_min:g} s (time step collapse at t = {self.t:.6g} s)")
        self.h = h
        self.order = order
        self.previous_error = None
        self.no_growth = True

    def at_new_time(self, y: np.ndarray) -> np.ndarray:
        """The accepted state as a state at the new time (BDF: it is one)."""
        return y

    def rate_at_new_time(self) -> np.ndarray | None:
        """The rates at the new time when the residual's are not (BDF: they are)."""
        return None

    def restart(self, h: float) -> None:
        """The equations changed under the state (the mesh motion's fallback): one BDF1 step
        h from the newest state alone, accepted without an error test (its change is the new
        equations', not a time error), then the history restarts from its result and the
        adaptive controller from no memory. Not a tiny step as at t = 0: on a moving state
        the mass terms ~1/h put Newton under its round-off floor (at h = 1e-8 s it stalled
        at |F| ~ 1e-9)."""
        self.history = History(self.t, self.history.states[0])
        self.projecting = self.remapping = True
        self.h = min(h, self.s.dt_max)
        self.order = 1 if self.s.adaptive else self.s.order
        self.failures = 0
        self.previous_error = None
        self.no_growth = False
        self.creep_mark, self.creep_attempts, self.creep_noted = self.t, 0, False

    # ------------------------------------------------------------------ checkpoints
    def state(self) -> dict:
        """Everything the stepper needs to go on exactly as it would have (plain numbers and
        numpy arrays; `previous_error` None is stored as NaN). Settings, targets and the norm
        come from the case, not from here."""
        return {"times": np.array(self.history.times, dtype=float),
                "states": np.array(self.history.states, dtype=float),
                "h": float(self.h), "order": int(self.order),
                "last_order": int(self.last_order),
                "steps_at_order": int(self.steps_at_order), "failures": int(self.failures),
                "previous_error": math.nan if self.previous_error is None
                else float(self.previous_error),
                "no_growth": bool(self.no_growth), "projecting": bool(self.projecting),
                "remapping": bool(self.remapping), "creep_mark": float(self.creep_mark),
                "creep_attempts": int(self.creep_attempts),
                "creep_noted": bool(self.creep_noted)}

    def set_state(self, state: dict) -> None:
        """The inverse of state(): history (newest first) and controller memory."""
        times, states = np.asarray(state["times"], dtype=float), state["states"]
        if times.ndim != 1 or len(states) != times.size or times.size == 0:
            raise ValueError("stepper state: times and states do not match")
        self.history.times = [float(t) for t in times]
        self.history.states = [np.array(y, dtype=float, copy=True) for y in states]
        self.h = float(state["h"])
        self.order = int(state["order"])
        self.last_order = int(state["last_order"])
        self.steps_at_order = int(state["steps_at_order"])
        self.failures = int(state["failures"])
        error = float(state["previous_error"])
        self.previous_error = None if math.isnan(error) else error
        self.no_growth = bool(state["no_growth"])
        self.projecting = bool(state.get("projecting", False))
        self.remapping = bool(state.get("remapping", False))
        self.creep_mark = float(state.get("creep_mark", self.history.times[0]))
        self.creep_attempts = int(state.get("creep_attempts", 0))
        self.creep_noted = bool(state.get("creep_noted", False))


# ----------------------------------------------------------------------------------------
# generalized-alpha


def generalized_alpha_parameters(rho_inf: float) -> tuple[float, float, float]:
    """(alpha_m, alpha_f, gamma) of the generalized-alpha method for first-order systems
    (Jansen, Whiting and Hulbert 2000): second order, unconditionally stable for linear
    problems, and rho_inf the amplification at dt -> infinity (1: no numerical damping, the
    midpoint rule; 0: the highest frequencies gone in one step)."""
    if not 0.0 <= rho_inf <= 1.0:
        raise ValueError(f"rho_inf must be within [0, 1], got {rho_inf}")
    alpha_m = 0.5 * (3.0 - rho_inf) / (1.0 + rho_inf)
    alpha_f = 1.0 / (1.0 + rho_inf)
    return alpha_m, alpha_f, 0.5 + alpha_m - alpha_f


def generalized_alpha_root(rho_inf: float, z: complex) -> complex:
    """The principal root of one generalized-alpha step of y' = lambda y, z = lambda h:
    what a mode is multiplied by per step."""
    alpha_m, alpha_f, gamma = generalized_alpha_parameters(rho_inf)
    # (y, h y') -> (y, h y'): alpha_m r1 - z alpha_f y1 = z (1 - alpha_f) y0 - (1 -
    # alpha_m) r0 and y1 - gamma r1 = y0 + (1 - gamma) r0
    lhs = np.array([[-z * alpha_f, alpha_m], [1.0, -gamma]], dtype=complex)
    rhs = np.array([[z * (1 - alpha_f), -(1 - alpha_m)], [1.0, 1 - gamma]], dtype=complex)
    roots = np.linalg.eigvals(np.linalg.solve(lhs, rhs))
    return complex(roots[np.argmin(np.abs(roots - np.exp(z)))])


class GeneralizedAlpha(Stepper):
    """The generalized-alpha method for M y' = f(t, y), on the Stepper's interface: the
    residual is taken at y_{n+alpha_f} = y_n + alpha_f (y_{n+1} - y_n) and t_{n+alpha_f},
    with the derivative y'_{n+alpha_m} = y'_n + alpha_m (y'_{n+1} - y'_n), where
    y_{n+1} = y_n + h ((1 - gamma) y'_n + gamma y'_{n+1}). In the unknown y_{n+1} alone the
    derivative is alpha_m / (gamma h) y_{n+1} + past, the BDF form the problem takes.

    y'_n is a second state carried from step to step. The first step (and the first after
    a restart) is a BDF1 step, tiny at t = 0, that gives a consistent y'_0 (a start from
    rest with loads switched on accelerates: y'_0 = 0 would ring undamped with rho_inf = 1).
    Entries with no time derivative (the pressure: `algebraic`) get no rate.

    Adaptive steps: the local error of the step is C h^3 y''', C the per-step error
    constant of the method's principal root (1/12 + (gamma - 1/2)^2), with y''' from the
    divided difference of the newest four states, as in BDF's estimate; with fewer states,
    the first-step test of Stepper (the change must stay within the tolerance)."""

    def __init__(self, settings: StepperSettings, t0: float, y0: np.ndarray,
                 targets: Sequence[float], norm: Norm, algebraic: np.ndarray | None = None):
        super().__init__(settings, t0, y0, targets, norm, algebraic)
        self.alpha_m, self.alpha_f, self.gamma = generalized_alpha_parameters(settings.rho_inf)
        # the per-step error of the principal root on y' = lambda y: C z^3, z = lambda h,
        # C = 1/12 + (gamma - 1/2)^2 (1/12: the midpoint rule at rho_inf = 1; 1/3 at 0)
        self.error_constant = 1.0 / 12.0 + (self.gamma - 0.5) ** 2
        self.order = 2
        self.rate = np.zeros_like(np.asarray(y0, dtype=float))   # y'_n
        self.rate_before: np.ndarray | None = None                # y'_{n-1}
        self.h_before: float | None = None
        self.projecting = True
        # the algebraic entries (the pressure) at t_{n+1}: the solved ones are at the
        # residual's time, alpha_f of the way (at_new_time)
        self.algebraic_new: np.ndarray | None = None

    def trial(self) -> Trial:
        h = self._landed(self.h)
        if self.projecting and not self.remapping:
            h = min(h, PROJECTION_STEP * max(1.0, self.targets[-1] if self.targets.size
                                             else 1.0))
        t_new = self.t + h
        ahead = self.targets[self.targets > self.t]
        if ahead.size and abs(t_new - ahead[0]) < 1e-9 * max(1.0, abs(ahead[0])):
            t_new = float(ahead[0])
        h = t_new - self.t
        y_n = self.history.states[0]
        if self.projecting:                       # BDF1 from the state alone
            return Trial(t_new, h, 1, np.array([1.0 / h, -1.0 / h]), -y_n / h, y_n.copy())
        a = self.alpha_m / (self.gamma * h)
        past = (1.0 - self.alpha_m / self.gamma) * self.rate - a * y_n
        guess = y_n + h * self.rate
        if self.rate_before is not None:          # + h^2/2 y'' (the rates' difference)
            guess = guess + 0.5 * h * h / self.h_before * (self.rate - self.rate_before)
        return Trial(t_new, h, 2, np.array([a]), past, guess, self.alpha_f, y_n,
                     self.t + self.alpha_f * h)

    def _new_rate(self, trial: Trial, y: np.ndarray) -> np.ndarray:
        y_n = self.history.states[0]
        if trial.order == 1:
            rate = (y - y_n) / trial.h
        else:
            rate = (y - y_n) / (self.gamma * trial.h) \
                - (1 - self.gamma) / self.gamma * self.rate
        if self.algebraic is not None:
            rate[self.algebraic] = 0.0
        return rate

    def judge(self, trial: Trial, y: np.ndarray) -> Verdict:
        hist = self.history
        y = np.asarray(y, dtype=float)
        if self.projecting:
            self._solved(trial, y)
            self.projecting = self.remapping = False
            self.failures = 0
            self.rate, self.rate_before, self.h_before = self._new_rate(trial, y), None, None
            start = np.array(y, copy=True)
            if self.algebraic is not None:
                start[self.algebraic] = 0.0       # the start's impulse: no guess from it
            self.history = History(trial.t, start)
            return Verdict(True, math.nan, "", orders={})
        y_ref = hist.states[0]
        first = len(hist) < 3
        if first:       # too few states for y''': the change must stay within tolerance
            err, name = self.norm(y - y_ref, y, y_ref, True)
        else:
            times = [trial.t, *hist.times[:3]]
            dd = divided_differences(times, [y, *hist.states[:3]], 3)[3]
            err, name = self.norm(6.0 * self.error_constant * trial.h**3 * dd, y, y_ref,
                                  False)
        errors = {2: err}
        if self.s.adaptive and err > 1.0:
            self._reject_error(trial, err, errors)
            return Verdict(False, err, name, reason="error", orders=errors)
        rate = self._new_rate(trial, y)
        self.rate_before, self.h_before, self.rate = self.rate, trial.h, rate
        self._solved(trial, y)
        self._accept(trial, y)
        if self.s.adaptive:
            self._propose(trial, err, errors, first)
        else:
            self._count_attempt()
            self.h = min(self.s.dt, 2.0 * trial.h) if self.failures == 0 else trial.h
            self.failures = 0
        return Verdict(True, err, name, orders=errors)

    def _solved(self, trial: Trial, y: np.ndarray) -> None:
        """The pressure at the new time from the one solved: the residual at t_{n+alpha_f}
        balances the fields there, y_n + alpha_f (y_{n+1} - y_n), so the pressure solved
        is read the same way, p_{n+alpha_f} = p_n + alpha_f (p_{n+1} - p_n): second order
        (read as p_{n+1} itself: first order, tests/test_time_convergence).
        p_{n+1} = p_n + (p_{n+alpha_f} - p_n) / alpha_f; an error in p_n is carried on
        times -(1 - alpha_f) / alpha_f = -rho_inf a step (none at 0, undamped at 1). A
        BDF1 step (the start, a restart) solves at the new time itself."""
        if self.algebraic is None:
            return
        solved = np.array(y[self.algebraic], copy=True)
        if trial.t_eval is None or self.algebraic_new is None:
            self.algebraic_new = solved
        else:
            before = self.algebraic_new
            self.algebraic_new = before + (solved - before) / trial.weight

    def rate_at_new_time(self) -> np.ndarray:
        """y'_{n+1}, for what is evaluated at the new time (the residual's rates are at
        t_{n+alpha_m})."""
        return self.rate

    def at_new_time(self, y: np.ndarray) -> np.ndarray:
        """The accepted state with its algebraic entries (the pressure) at the new time
        (_solved). Measured on Turek-Hron FSI3 at dt 5 ms, the drag's amplitude against a
        0.5 ms run: 1.2 % off with the solved pressure taken to t_{n+1} along the line
        through the last two, 0.6 % with a parabola through three, 0.01 % read this way."""
        if self.algebraic is None or self.algebraic_new is None:
            return y
        out = np.array(y, copy=True)
        out[self.algebraic] = self.algebraic_new
        return out

    def _propose(self, trial: Trial, err: float, errors: dict[int, float], first: bool) -> None:
        if first:
            ratio = SAFETY / max(err, 1e-10)      # the change grows like h
        elif self.previous_error is not None:
            ratio = self._pi_ratio(err, self.previous_error, 2)
        else:
            ratio = self._i_ratio(err, 2)
        ratio = max(min(ratio, MAX_RATIO[2], 1.0 if self.no_growth else math.inf), 0.5)
        self.previous_error = err
        self.no_growth = False
        self.failures = 0
        self.h = min(trial.h * ratio, self.s.dt_max)

    def _reject_error(self, trial: Trial, err: float, errors: dict[int, float]) -> None:
        self.failures += 1
        floor = 0.1 if self.failures >= 2 else MIN_RATIO
        ratio = min(0.9, max(floor, self._i_ratio(err, 2)))
        self._cut(trial.h * ratio, 2, f"error estimate {err:.3g} > 1")

    def solve_failed(self, trial: Trial, why: str) -> None:
        super().solve_failed(trial, why)
        self.order = 2

    def restart(self, h: float) -> None:
        super().restart(h)
        self.order = 2
        self.rate_before = self.h_before = None

    def state(self) -> dict:
        """Stepper.state() with, after the history's states, the rates y'_n, y'_{n-1} and
        the algebraic entries at t_n (as a whole state, zero elsewhere)."""
        out = super().state()
        rates = [self.rate] + ([self.rate_before] if self.rate_before is not None else [])
        solved = []
        if self.algebraic is not None and self.algebraic_new is not None:
            full = np.zeros_like(self.rate)
            full[self.algebraic] = self.algebraic_new
            solved.append(full)
        out["states"] = np.array([*self.history.states, *rates, *solved], dtype=float)
        out["n_rates"] = len(rates) + len(solved)        # what follows the history
        out["n_solved"] = len(solved)
        out["solved_times"] = np.array([self.t] * len(solved), dtype=float)
        out["h_before"] = math.nan if self.h_before is None else float(self.h_before)
        return out

    def set_state(self, state: dict) -> None:
        n_after, n_solved = int(state["n_rates"]), int(state["n_solved"])
        states = list(state["states"])
        after = states[len(states) - n_after:]
        super().set_state({**state, "states": states[:len(states) - n_after]})
        rates, solved = after[:n_after - n_solved], after[n_after - n_solved:]
        self.rate = np.array(rates[0], dtype=float, copy=True)
        self.rate_before = np.array(rates[1], dtype=float, copy=True) if len(rates) > 1 \
            else None
        times = np.atleast_1d(np.asarray(state["solved_times"], dtype=float))
        self.algebraic_new = None
        if self.algebraic is not None and solved:
            values = [np.array(v, dtype=float)[self.algebraic] for v in solved]
            if len(values) == 1:
                self.algebraic_new = values[0]
            else:    # an older checkpoint: the last two solved, to t_n along their line
                (t0, t1), (p0, p1) = times[-2:], values[-2:]
                self.algebraic_new = p1 + (self.t - t1) / (t1 - t0) * (p1 - p0)
        h_before = float(state["h_before"])
        self.h_before = None if math.isnan(h_before) else h_before


def make_stepper(settings: StepperSettings, t0: float, y0: np.ndarray,
                 targets: Sequence[float], norm: Norm,
                 algebraic: np.ndarray | None = None) -> Stepper:
    """The time stepper the settings ask for: BDF (Stepper) or GeneralizedAlpha."""
    kind = GeneralizedAlpha if settings.scheme == "generalized_alpha" else Stepper
    return kind(settings, t0, y0, targets, norm, algebraic)


# ----------------------------------------------------------------------------------------
# output times and a test oracle


def output_times(end: float, interval: float) -> np.ndarray:
    """Times at which fields and tables are written: interval, 2 interval, ..., end."""
    n = int(np.floor(end / interval + 1e-9))
    times = [interval * (i + 1) for i in range(n)]
    if not times or end - times[-1] > 1e-9 * end:
        times.append(end)
    return np.array(times)


def wrms(rtol: float, atol: float) -> Norm:
    """The weighted RMS norm of IDA/CVODE on plain arrays (for ODE tests)."""
    def norm(e, y, y_ref, first):
        weight = 1.0 / (rtol * np.maximum(np.abs(y), np.abs(y_ref)) + atol)
        return float(np.sqrt(np.mean((np.asarray(e) * weight) ** 2))), "y"
    return norm


@dataclass
class OdeResult:
    t: np.ndarray
    y: np.ndarray
    orders: np.ndarray
    rejected: int
    steps: int


def solve_ode(f: Callable[[float, np.ndarray], np.ndarray],
              jac: Callable[[float, np.ndarray], np.ndarray], y0, t_end: float,
              settings: StepperSettings, norm: Norm, targets: Sequence[float] = (),
              exact: Callable[[float], np.ndarray] | None = None) -> OdeResult:
    """y' = f(t, y) by the Stepper, with Newton on alpha_0 y + past - f(t, y) = 0. The test
    oracle of the controller. With `exact` (fixed steps), the start-up values are exact so
    that a test sees the order itself."""
    y0 = np.atleast_1d(np.asarray(y0, dtype=float))
    st = make_stepper(settings, 0.0, y0, [*targets, t_end], norm)
    ts, ys, ks, rejected = [0.0], [y0], [0], 0
    while not st.done(t_end):
        tr = st.trial()
        if exact is not None and len(st.history) < settings.order:
            y = np.atleast_1d(exact(tr.t))
        else:
            y = tr.guess.copy()
            t_eval, w = tr.t if tr.t_eval is None else tr.t_eval, tr.weight
            before = tr.previous if tr.previous is not None else 0.0
            for _ in range(50):
                at = w * y + (1 - w) * before
                r = tr.alpha[0] * y + tr.past - f(t_eval, at)
                J = tr.alpha[0] * np.eye(y.size) - w * np.atleast_2d(jac(t_eval, at))
                dy = np.linalg.solve(J, r)
                y -= dy
                if np.max(np.abs(dy)) <= 1e-14 * (1 + np.max(np.abs(y))):
                    break
        verdict = st.judge(tr, y)
        if verdict.accepted:
            ts.append(tr.t)
            ys.append(y.copy())
            ks.append(tr.order)
        else:
            rejected += 1
    return OdeResult(np.array(ts), np.array(ys), np.array(ks), rejected, len(ts) - 1)
