"""Airfoil section numbers from the section's thickness and camber.

The paper's redesign advice (Sec. XIII) is about the section: a thinner airfoil weighs
less and drags less, and a better-shaped one lifts more at zero angle of attack. To let
an optimiser act on that, `SectionModel` derives the `boomerang_jax.Airfoil` numbers
from the thickness ratio ``t`` and the maximum camber ``f`` of the mean line (fractions
of chord):

- lift, thin-airfoil theory (Abbott & von Doenhoff, *Theory of Wing Sections*, 1959,
  Sec. 4.3; a parabolic mean line has zero-lift angle ``-2 f``):
  ``C_l0 = e_0 4 pi f`` and ``C_la = e_a 2 pi``, where the efficiencies ``e_0``, ``e_a``
  are the fractions of the inviscid values the real section delivers (viscous losses,
  reversed flow, and for the paper's 3D set the finite blade);
- profile drag, Hoerner's thickness form factor (S. F. Hoerner, *Fluid-Dynamic Drag*,
  1965, Ch. 6, Eqn 27): ``C_d0 = 2 C_f (1 + 2 t + 60 t^4)``.

`SectionModel.calibrated` picks ``e_0``, ``e_a`` and ``C_f`` so that a design's own
airfoil is reproduced exactly at its own thickness and a stated camber; the model then
extrapolates from there. Its limits, stated plainly: the lift does not depend on
thickness (thin-airfoil theory has no thickness term at this order), so the paper's
"less flow separation, more lift" is represented only by camber; mass follows
thickness through `boomerang_jax.mass` (the section area is proportional to ``t``).
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, Float

from .design import Airfoil
from .validation import check_range


def form_factor(thickness_ratio):
    """Hoerner's profile-drag thickness factor ``1 + 2 t + 60 t^4``."""
    t = thickness_ratio
    return 1.0 + 2.0 * t + 60.0 * t**4


class SectionModel(eqx.Module):
    """Airfoil numbers from thickness and camber (see the module docstring).

    ``camber``: maximum camber of the mean line / chord; ``lift_efficiency`` and
    ``slope_efficiency``: fractions of thin-airfoil ``C_l0 = 4 pi f`` and
    ``C_la = 2 pi`` realised; ``skin_friction``: ``C_f`` of Hoerner's drag formula.
    """

    camber: Float[Array, ""] = eqx.field(converter=jnp.asarray)
    lift_efficiency: Float[Array, ""] = eqx.field(converter=jnp.asarray)
    slope_efficiency: Float[Array, ""] = eqx.field(converter=jnp.asarray)
    skin_friction: Float[Array, ""] = eqx.field(converter=jnp.asarray)

    def __check_init__(self):
        check_range("section.camber", self.camber, low=0.0, high=0.2, low_open=False)
        check_range("section.lift_efficiency", self.lift_efficiency, low=0.0, high=1.5)
        check_range("section.slope_efficiency", self.slope_efficiency, low=0.0, high=1.5)
        check_range("section.skin_friction", self.skin_friction, low=0.0, high=0.1)

    @classmethod
    def calibrated(cls, airfoil: Airfoil, camber) -> "SectionModel":
        """The model that reproduces ``airfoil`` at its thickness for a section of the
        given ``camber`` (e.g. the paper's flat-bottomed section: about half its
        thickness)."""
        camber = jnp.asarray(camber, dtype=float)
        return cls(
            camber=camber,
            lift_efficiency=airfoil.cl0 / (4.0 * jnp.pi * camber),
            slope_efficiency=airfoil.cl_alpha / (2.0 * jnp.pi),
            skin_friction=airfoil.cd0 / (2.0 * form_factor(airfoil.thickness_ratio)),
        )

    def airfoil(self, base: Airfoil, thickness_ratio=None, camber=None) -> Airfoil:
        """``base`` with ``cl0``, ``cl_alpha``, ``cd0`` (and ``thickness_ratio``) derived
        from the given thickness and camber (defaults: ``base``'s thickness, the model's
        camber). Traceable: built with ``eqx.tree_at``, so not re-validated."""
        t = base.thickness_ratio if thickness_ratio is None else jnp.asarray(thickness_ratio)
        f = self.camber if camber is None else jnp.asarray(camber)
        return eqx.tree_at(
            lambda a: (a.cl0, a.cl_alpha, a.cd0, a.thickness_ratio),
            base,
            (
                self.lift_efficiency * 4.0 * jnp.pi * f,
                self.slope_efficiency * 2.0 * jnp.pi + 0.0 * f,
                2.0 * self.skin_friction * form_factor(t),
                t + 0.0 * f,
            ),
        )
