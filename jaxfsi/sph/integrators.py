"""Time integrators of the fluid: the paper's leapfrog and a symplectic position Verlet.

Each takes ``rates(aux, x, v, rho) -> (aux, dv_dt, drho_dt)``, where ``aux`` is what the
rates refresh as they go (the neighbour list), and advances ``(x, v, rho)`` by dt.
"""

import abc

import equinox as eqx


class AbstractIntegrator(eqx.Module):
    evaluations_per_step: eqx.AbstractClassVar[int]
    #: the last rate evaluation of a step is at its new positions (what it found there,
    #: the wall crossings, holds for them)
    rates_at_new_positions: eqx.AbstractClassVar[bool]

    @abc.abstractmethod
    def advance(self, rates, aux, x, v, rho, dv_dt, drho_dt, dt):
        """One step from the rates ``dv_dt, drho_dt`` last evaluated at (x, v, rho);
        returns ``(aux, x, v, rho, dv_dt, drho_dt)`` at the new time."""


class Leapfrog(AbstractIntegrator):
    """Kick-drift-kick leapfrog with one rate evaluation a step (Liu & Liu 2003, the paper).

    The rates at t + dt are evaluated at the drifted positions with the velocity and
    density predicted from the previous rates, then complete the second half kick.
    """

    evaluations_per_step = 1
    rates_at_new_positions = True

    def advance(self, rates, aux, x, v, rho, dv_dt, drho_dt, dt):
        v_half = v + 0.5 * dt * dv_dt
        rho_half = rho + 0.5 * dt * drho_dt
        x_new = x + dt * v_half
        aux, dv_new, drho_new = rates(
            aux, x_new, v_half + 0.5 * dt * dv_dt, rho_half + 0.5 * dt * drho_dt
        )
        v_new = v_half + 0.5 * dt * dv_new
        return aux, x_new, v_new, rho_half + 0.5 * dt * drho_new, dv_new, drho_new


class Symplectic(AbstractIntegrator):
    """Symplectic position Verlet (as in DualSPHysics), two rate evaluations a step.

    Half drift and kick with the rates at t, rates at t + dt/2, full kick, half drift;
    the density takes the update ``rho (2 - eps) / (2 + eps)``, eps = -(drho/rho) dt.
    """

    evaluations_per_step = 2
    rates_at_new_positions = False

    def advance(self, rates, aux, x, v, rho, dv_dt, drho_dt, dt):
        aux, dv0, drho0 = rates(aux, x, v, rho)
        x_half = x + 0.5 * dt * v
        v_half = v + 0.5 * dt * dv0
        rho_half = rho + 0.5 * dt * drho0
        aux, dv_half, drho_half = rates(aux, x_half, v_half, rho_half)
        v_new = v + dt * dv_half
        eps = -drho_half / rho_half * dt
        rho_new = rho * (2.0 - eps) / (2.0 + eps)
        return aux, x_half + 0.5 * dt * v_new, v_new, rho_new, dv_half, drho_half


#: the integrators by name
INTEGRATORS = {"leapfrog": Leapfrog(), "symplectic": Symplectic()}
