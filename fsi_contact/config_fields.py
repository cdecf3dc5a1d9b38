"""The building blocks of the config classes, which config.py and every scene's
geometry, materials and boundary sections share: `spec` (a field with its unit, bounds and
documentation), load histories, and the fluid and solid materials."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal


def number_text(x: float) -> str:
    """A number as a config would spell it: 5e6, not 5e+06."""
    return f"{x:g}".replace("e+0", "e").replace("e+", "e").replace("e-0", "e-")


def spec(default: Any = dataclasses.MISSING, *, unit: str = "", doc: str = "",
         gt: float | None = None, ge: float | None = None,
         lt: float | None = None, le: float | None = None,
         default_factory: Any = dataclasses.MISSING) -> Any:
    """A dataclass field with its unit, bounds and one-line documentation."""
    meta = {"unit": unit, "doc": doc, "gt": gt, "ge": ge, "lt": lt, "le": le}
    if default_factory is not dataclasses.MISSING:
        return field(default_factory=default_factory, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class TimeFunction:
    """A load history: offset + amplitude * s(t / ramp_time).

    s = 1 (constant), min(x, 1) (ramp), or (1 - cos(pi min(x, 1))) / 2 (smooth_ramp, the
    Turek-Hron start-up). The unit is that of the quantity it drives.
    """

    kind: Literal["constant", "ramp", "smooth_ramp"] = spec(
        "ramp", doc="constant; ramp: linear up to ramp_time; smooth_ramp: (1 - cos) / 2 up to "
        "ramp_time (Turek-Hron's start)")
    offset: float = spec(0.0, doc="value at t = 0 (ramps) or the constant part")
    amplitude: float = spec(0.0, doc="added by t = ramp_time")
    ramp_time: float = spec(1.0, unit="s", gt=0.0, doc="duration of the ramp")

    def __call__(self, t: float) -> float:
        x = min(max(t, 0.0) / self.ramp_time, 1.0)
        s = {"constant": 1.0, "ramp": x, "smooth_ramp": 0.5 * (1.0 - math.cos(math.pi * x))}
        return self.offset + self.amplitude * s[self.kind]

    def rate(self, t: float) -> float:
        """d/dt of the history (a prescribed displacement's velocity)."""
        if self.kind == "constant" or not 0.0 <= t < self.ramp_time:
            return 0.0
        x = t / self.ramp_time
        ds = 1.0 if self.kind == "ramp" else 0.5 * math.pi * math.sin(math.pi * x)
        return self.amplitude * ds / self.ramp_time

    def integral(self, t: float) -> float:
        """The history's integral from 0 to t (a prescribed velocity's displacement)."""
        t = max(t, 0.0)
        T, x = self.ramp_time, min(t / self.ramp_time, 1.0)
        during = {"constant": x, "ramp": 0.5 * x * x,
                  "smooth_ramp": 0.5 * (x - math.sin(math.pi * x) / math.pi)}[self.kind]
        after = max(t - T, 0.0) / T                 # s = 1 once the ramp is over
        return self.offset * t + self.amplitude * T * (during + after)


@dataclass(frozen=True)
class Fluid:
    """Incompressible Newtonian fluid; each scene sets its own defaults."""

    density: float = spec(1000.0, unit="kg/m^3", gt=0.0, le=1e5, doc="fluid density rho")
    viscosity: float = spec(1.0e-3, unit="Pa s", gt=0.0, le=1e3, doc="dynamic viscosity mu")


@dataclass(frozen=True)
class Solid:
    """St Venant-Kirchhoff in plane strain; each scene sets its own defaults."""

    young_modulus: float = spec(1.0e6, unit="Pa", gt=0.0, le=1e12,
                                doc="Young's modulus E (St Venant-Kirchhoff)")
    poisson_ratio: float = spec(0.3, gt=-1.0, lt=0.5, doc="Poisson's ratio nu")
    density: float = spec(1000.0, unit="kg/m^3", gt=0.0, le=1e5,
                          doc="density in the reference configuration")
    damping: float = spec(0.0, unit="s", ge=0.0, le=1.0, doc=(
        "Kelvin-Voigt retardation time beta: S = C:(E + beta dE/dt); a mode of angular "
        "frequency omega gets the damping ratio beta omega / 2"))
