"""Online identification of the contact law, for force tracking in an unknown environment.

A TTCAF-style controller holds the force through its reference penetration
``delta_d = F^-1(f_d)``: it is only as good as the believed law ``F``. A
:class:`ContactIdentifier` fits the law online, per control sample and at a
bounded cost, from a force signal (its *source*) and the measured penetration
``d`` (m, measured from the **believed** plane, so that an unknown surface
offset is part of the law) and rate ``v = d'`` (m/s):

    f_n = F(d, v) = f_s theta^T phi(d / d_s, v / v_s)

with scaled units (``f_s`` the largest desired force, ``d_s`` the largest
believed penetration, ``v_s`` the largest believed penetration rate) so that
every column of ``phi`` is of order one. The bases (registry names):

* ``linear``: ``phi = [1, d, v]``, an affine spring-damper: stiffness
  ``f_s / d_s theta_1`` (N/m), surface offset ``-theta_0 d_s / theta_1`` (m),
  damping ``f_s / v_s theta_2`` (N s/m);
* ``hunt-crossley``: ``phi = [1, d, d^2, d^3, v, d v]``, any smooth
  stiffening law with a penetration-dependent damping (a Hunt-Crossley law
  over its operating range); it is evaluated only over the penetrations its
  data cover and extended linearly outside them (no extrapolation of the
  cubic);
* ``auto``: both; the affine fit is used first and the richer one takes over
  once it is trusted and explains the data clearly better (residual below
  ``auto_ratio`` times the affine one);
* ``none``: no identification (the controller keeps its belief).

**Sources.** ``momentum`` (default): an own low-gain momentum observer
(``gain`` about 20 1/s), with ``beta = h - Mdot v`` integrated by the trapezoid.
Its discrete response to a contact torque ``tau_ext`` is exactly
``r_k = a r_{k-1} + (1 - a) tau_ext``, ``a = 1 - K_O T``, with ``tau_ext``
averaged over the period; the same filter is applied to the regressors in joint
space (``G_k = a G_{k-1} + (1 - a) mean(J^T n phi^T)``, a *matched filter*), so
that ``r_k = G_k theta`` holds exactly for a law in the basis and the observer's
lag is not read as model error. The fitted scalar is the projection
``c^T r_k = c^T G_k theta`` with ``c^T = n^T (J J^T + eps I)^-1 J``. ``sensor``:
the measured force, no filter. ``fuzzy``: the controller's own estimate (its lag
and bias enter the fit: a comparison, not a recommendation).

**Fit.** Exponentially weighted least squares in information form with a ridge
prior at the belief (``A = lambda A + (1 - lambda) R0 + g g^T``,
``b = lambda b + (1 - lambda) R0 theta_0 + g y``, ``theta = A^-1 b``): the prior
keeps a constant weight ``prior_weight`` (in samples) whatever the memory, the
forgetting factor acts on accepted samples only. Fixed-size arrays; one small
``p x p`` solve per accepted sample.

**Gates.** A sample enters the fit only when contact has been seen for the
whole memory of the observer before it (``a^m < 1e-4``); out of contact zero is
pushed into the matched filter. Contact is a source force above 5 % of the
largest desired force before trust, and after trust a measured penetration
beyond the identified surface. Once trusted, samples whose a-priori error
exceeds ``outlier_sigma`` standard deviations are dropped.

**Trust.** At least ``trust_samples`` accepted samples, a positive slope over
the operating range the data cover, and a predicted standard deviation of the
model below ``trust_tolerance`` times the largest desired force at both ends of
that range. Stiffness is bounded to ``stiffness_bounds`` times the belief.

The controller side (reference from the identified inverse, feed-forward from
the identified law at the measured penetration, integral term, the stiff-contact
force law) is in :mod:`ttcaf_pin.controllers`; the settings it reads live here so
that one ``[identification]`` table configures both.

Modules: :mod:`.base` (the :class:`ContactIdentifier` interface, the registry
:data:`IDENTIFIERS`, ``none``), :mod:`.bases` (the regressors),
:mod:`.least_squares`, :mod:`.source` (the matched momentum observer),
:mod:`.fit` (``linear``, ``hunt-crossley``, ``auto``). The moving-surface
tracker ``track`` is :mod:`ttcaf_pin.estimation.tracking`.
"""

from .base import (
    FEEDFORWARDS,
    IDENTIFIERS,
    LAWS,
    SOURCES,
    ContactIdentifier,
    NoIdentifier,
    available_identifiers,
    make_identifier,
    register_identifier,
    resolve_identifier,
)
from .bases import BASES, hunt_crossley_basis, linear_basis
from .fit import AutoIdentifier, BasisIdentifier, HuntCrossleyIdentifier, LinearIdentifier
from .least_squares import RecursiveLeastSquares
from .source import MatchedMomentumSource

__all__ = [
    "RecursiveLeastSquares",
    "MatchedMomentumSource",
    "ContactIdentifier",
    "NoIdentifier",
    "BasisIdentifier",
    "LinearIdentifier",
    "HuntCrossleyIdentifier",
    "AutoIdentifier",
    "IDENTIFIERS",
    "SOURCES",
    "LAWS",
    "FEEDFORWARDS",
    "BASES",
    "register_identifier",
    "make_identifier",
    "resolve_identifier",
    "available_identifiers",
    "linear_basis",
    "hunt_crossley_basis",
]
