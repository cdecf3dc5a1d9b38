"""St Venant-Kirchhoff structure in plane strain: linear elastic at large strain, with an
optional Kelvin-Voigt viscosity proportional to the elastic stiffness:
S = C : (E + beta dE/dt), dE/dt = sym(F^T Grad v), so a vibration mode of angular frequency
omega gets the damping ratio beta omega / 2 (beta, s: the retardation time)."""

import ufl

from .kinematics import deformation_gradient, green_strain


def lame(young_modulus: float, poisson_ratio: float) -> tuple[float, float]:
    """Plane-strain Lame parameters (lambda, mu)."""
    E, nu = young_modulus, poisson_ratio
    return E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))


def stiffness(E, lmbda, mu):
    """C : E, the isotropic elasticity tensor applied to a strain."""
    return lmbda * ufl.tr(E) * ufl.Identity(E.ufl_shape[0]) + 2 * mu * E


def strain_rate(d, v):
    """dE/dt = sym(F^T Grad v)."""
    return ufl.sym(deformation_gradient(d).T * ufl.grad(v))


def second_piola(d, lmbda, mu, v=None, beta=0.0):
    E = green_strain(deformation_gradient(d))
    if v is not None and beta:
        E = E + beta * strain_rate(d, v)                # + beta dE/dt
    return stiffness(E, lmbda, mu)


def strain_energy(d, lmbda, mu):
    """W = E : C : E / 2 per unit reference volume."""
    E = green_strain(deformation_gradient(d))
    return 0.5 * ufl.inner(stiffness(E, lmbda, mu), E)


def damping_dissipation(d, v, lmbda, mu, beta):
    """The Kelvin-Voigt part's power per unit reference volume, beta dE/dt : C : dE/dt."""
    rate = strain_rate(d, v)
    return beta * ufl.inner(stiffness(rate, lmbda, mu), rate)


def out_of_plane_stress(d, lmbda):
    """Plane strain: E_zz = 0, so S_zz = lambda tr(E) (of the in-plane E)."""
    return lmbda * ufl.tr(green_strain(deformation_gradient(d)))


def linear_stress(u, lmbda, mu):
    """Small-strain stress C : sym(grad u) (the structure linearised at rest)."""
    return stiffness(ufl.sym(ufl.grad(u)), lmbda, mu)


def first_piola(d, lmbda, mu, v=None, beta=0.0):
    return deformation_gradient(d) * second_piola(d, lmbda, mu, v, beta)


def momentum(d, dvdt, psi, rho, lmbda, mu, dx, body_force=None, v=None, beta=0.0):
    """rho v' . psi + P : Grad psi - rho b . psi (per unit reference volume)."""
    form = ufl.inner(first_piola(d, lmbda, mu, v, beta), ufl.grad(psi)) * dx
    if dvdt is not None:
        form += rho * ufl.inner(dvdt, psi) * dx
    if body_force is not None:
        form -= rho * ufl.inner(body_force, psi) * dx
    return form


def kinematics(dddt, v, phi, dx):
    """d' = v, weakly, on the structure; in a steady solve (dddt None) this says v = 0."""
    rate = -v if dddt is None else dddt - v
    return ufl.inner(rate, phi) * dx
