"""Hertz line contact (plane strain): a cylinder pressed onto a block; structure only.

Half model (x >= 0, symmetry on x = 0): a quarter disk of radius R touching the block's
top at the origin, its flat top pushed down by a prescribed displacement (displacement
control: a pressure-loaded cylinder would float, held only by the first contact node);
the block's bottom is fixed. The load P is the measured contact force.
The two contact meshes do not match, so the pairing interpolates. Reference: Hertz
(Johnson, Contact Mechanics, 1985, section 4.3) for two elastic bodies of the same material:
  1/E* = 2 (1 - nu^2) / E,  a = sqrt(4 P R / (pi E*)),  p0 = 2 P / (pi a),
with P the load per unit length of the whole cylinder (twice the half model's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ..conditions import Fixed, Scales
from ..config_fields import Solid, TimeFunction, spec
from ..errors import GeometryError
from .base import Physics
from .gmsh_tools import add_physical_groups, midpoint, refine_towards, set_mesh_options


@dataclass(frozen=True)
class Geometry:
    radius: float = spec(0.01, unit="m", gt=0.0, le=10.0, doc="cylinder radius R")
    block_width: float = spec(0.04, unit="m", gt=0.0, le=10.0, doc="half width of the block")
    block_height: float = spec(0.04, unit="m", gt=0.0, le=10.0,
                               doc="height of the block (its bottom is fixed)")

    def check(self, path: str) -> None:
        if self.block_width < 2 * self.radius:
            raise GeometryError(f"{path or 'geometry'}.block_width: must be at least twice "
                                "the radius (the contact zone must sit well inside)")


def _elastic():
    return Solid(young_modulus=1.0e7, poisson_ratio=0.3, density=1000.0)


@dataclass(frozen=True)
class Materials:
    block: Solid = field(default_factory=_elastic)
    indenter: Solid = field(default_factory=_elastic)


@dataclass(frozen=True)
class Boundary:
    top_displacement: TimeFunction = field(default_factory=lambda: TimeFunction(
        kind="ramp", offset=0.0, amplitude=1.0e-4, ramp_time=1.0))   # m, downwards


def reference(cfg, load_per_length: float) -> dict[str, float]:
    """Hertz's half-width and peak pressure under the whole cylinder's load P (N/m)."""
    m = cfg.materials.block
    e_star = m.young_modulus / (2 * (1 - m.poisson_ratio**2))
    a = math.sqrt(4 * load_per_length * cfg.geometry.radius / (math.pi * e_star))
    return {"half_width_m": a, "peak_pressure_Pa": 2 * load_per_length / (math.pi * a)}


def build_gmsh(cfg, model) -> None:
    g, m = cfg.geometry, cfg.mesh
    occ = model.occ
    r = g.radius
    block = occ.addRectangle(0.0, -g.block_height, 0.0, g.block_width, g.block_height)
    disk = occ.addDisk(0.0, r, 0.0, r, r)
    box = occ.addRectangle(0.0, 0.0, 0.0, r, r)
    indenter, _ = occ.intersect([(2, disk)], [(2, box)])
    occ.synchronize()
    cells = {"block": [block], "indenter": [e[1] for e in indenter]}
    facets = {n: [] for n in ("contact_block", "contact_indenter", "load", "fixed_block",
                              "symmetry")}
    tol = 1e-9 * r
    for _, c in model.getEntities(1):
        x, y = midpoint(model, c)
        if abs(x) < tol:
            facets["symmetry"].append(c)
        elif abs(y + g.block_height) < tol:
            facets["fixed_block"].append(c)
        elif abs(y - r) < tol:
            facets["load"].append(c)
        elif abs(math.hypot(x, y - r) - r) < 1e-6 * r:
            facets["contact_indenter"].append(c)
        elif abs(y) < tol:
            facets["contact_block"].append(c)
        # the block's right side stays free (untagged)
    add_physical_groups(model, cells, facets)
    s = m.scale()
    thr = refine_towards(model, facets["contact_block"] + facets["contact_indenter"],
                         m.size_interface * s, m.size_bulk * s, 0.0, 0.5 * r, 400)
    fields = model.mesh.field
    near_origin = fields.add("MathEval")     # finest where the contact zone is: |x| < r / 5
    fields.setString(near_origin, "F", f"{m.size_interface * s}*(1+max(0,x-{0.2 * r})/"
                                       f"{0.02 * r})")
    both = fields.add("Max")
    fields.setNumbers(both, "FieldsList", [thr, near_origin])
    fields.setAsBackgroundMesh(both)
    set_mesh_options()
    model.mesh.generate(2)


class Hertz:
    """Contact without fluid: the analytic line-contact benchmark."""

    name = "hertz"
    Geometry, Materials, Boundary = Geometry, Materials, Boundary
    cell_tags = ("block", "indenter")
    facet_tags = ("contact_block", "contact_indenter", "load", "fixed_block", "symmetry")
    interfaces = ()
    contact_pair = ("contact_block", "contact_indenter")
    geometry_order = 2

    @staticmethod
    def physics(cfg):
        return Physics(fluid=False, structure=True, mesh_motion=False,
                       contact=cfg.contact.method != "none",
                       transient=cfg.time.scheme != "steady")

    build = staticmethod(build_gmsh)

    @staticmethod
    def expected_measures(cfg) -> dict[str, float]:
        g = cfg.geometry
        return {"block": g.block_width * g.block_height, "fixed_block": g.block_width,
                "load": g.radius, "contact_block": g.block_width}

    @staticmethod
    def fluid(cfg):
        return None

    @staticmethod
    def solids(cfg) -> dict:
        return {"block": cfg.materials.block, "indenter": cfg.materials.indenter}

    @staticmethod
    def loads(cfg) -> list:
        return []

    @staticmethod
    def dirichlet(cfg) -> list:
        down = cfg.boundary.top_displacement
        return [Fixed("d", ("load",), component=1, component_value=lambda t: -down(t)),
                Fixed("v", ("load",), component=1),
                Fixed("d", ("symmetry",), component=0), Fixed("v", ("symmetry",), component=0),
                Fixed("d", ("fixed_block",)), Fixed("v", ("fixed_block",))]

    @staticmethod
    def scales(cfg) -> Scales:
        top = cfg.boundary.top_displacement
        r = cfg.geometry.radius
        strain = max(abs(top.offset + top.amplitude), 1e-12) / r
        return Scales(length=r, velocity=r / cfg.time.end,
                      stress=cfg.materials.block.young_modulus * strain)

    @staticmethod
    def quantities(cfg) -> list:
        return []
