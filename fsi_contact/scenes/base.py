"""What every scene declares besides its geometry: which physics the case has."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Physics:
    """Which parts of the monolithic problem a case needs (nothing else gets built)."""

    fluid: bool
    structure: bool
    mesh_motion: bool
    contact: bool
    transient: bool

    def fields(self) -> tuple[str, ...]:
        """The unknown fields: velocity where there is fluid or inertia (a steady
        structure-only case has none), displacement where something deforms, pressure
        with fluid."""
        names = []
        if self.fluid or self.transient:
            names.append("v")
        if self.structure or self.mesh_motion:
            names.append("d")
        if self.fluid:
            names.append("p")
        return tuple(names)

    def describe(self) -> str:
        parts = [name for name in ("fluid", "structure", "mesh_motion", "contact")
                 if getattr(self, name)]
        return " + ".join(parts) + (", transient" if self.transient else ", steady")
