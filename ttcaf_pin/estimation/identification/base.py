"""The contact-identifier interface: :class:`ContactIdentifier`, its registry, ``"none"``.

A user identifier subclasses :class:`ContactIdentifier`, sets ``name``,
implements :meth:`~ContactIdentifier.reset`, :meth:`~ContactIdentifier.update`,
:meth:`~ContactIdentifier.force` and :meth:`~ContactIdentifier.slope`, and
registers with :func:`register_identifier`; a scenario names it in
``[identification] model`` by its name or by an import path ``"package.module:Class"``.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar, TypeVar

import numpy as np

from ...contact import ContactModel, Plane
from ...exceptions import ConfigurationError
from ...registry import Registry
from ...robot import Robot
from ...validate import choice, nonnegative, positive

__all__ = [
    "ContactIdentifier",
    "NoIdentifier",
    "IDENTIFIERS",
    "SOURCES",
    "LAWS",
    "FEEDFORWARDS",
    "register_identifier",
    "make_identifier",
    "resolve_identifier",
    "available_identifiers",
]

#: Force signals the fit can read (``[identification] source``).
SOURCES = ("momentum", "fuzzy", "sensor")
#: Controller laws with an identifier (``[identification] law``).
LAWS = ("auto", "position", "force")
#: What the controller feeds forward once the law is trusted (``[identification] feedforward``).
FEEDFORWARDS = ("model", "estimator")


class ContactIdentifier(ABC):
    """Base of every contact identifier (registry :data:`IDENTIFIERS`).

    Life cycle: :meth:`reset` once, then :meth:`update` once per control sample
    (before the controller uses :meth:`force`, :meth:`inverse`, :meth:`slope`).
    All penetrations are measured from the **believed** plane (m); forces are
    normal magnitudes (N, pressing positive).

    Controller settings (read by :class:`~ttcaf_pin.controllers.Controller`):

    Args:
        source: ``"momentum"`` (own observer), ``"fuzzy"`` (the controller's
            estimate) or ``"sensor"`` (the measured force).
        forgetting: Forgetting factor per accepted sample (0.9995 at 1 kHz:
            about 2 s of memory).
        gain: Gain of the source observer (1/s).
        prior_weight: Weight of the ridge prior at the belief (in samples).
        trust_samples: Accepted samples needed before trust.
        trust_tolerance: Predicted standard deviation at the ends of the
            operating range, as a fraction of the largest desired force.
        outlier_sigma: Outlier gate once trusted (standard deviations).
        stiffness_bounds: ``(lo, hi)`` times the believed stiffness.
        feedforward: ``"model"`` (identified law at the measured penetration and
            rate) or ``"estimator"`` (the controller's estimate) once trusted.
        k_i: Integral gain on ``f_d - F(d_measured)`` (1/s), normalised by the
            local slope (a penetration correction); 0 disables it.
        time_constant: Blend and reference-following time constant (s).
        search_rate: Speed (m/s) at which the reference moves into the surface
            while no force is seen before trust; 0 disables the search.
        law: ``"position"`` (reference penetration + identified feed-forward),
            ``"force"`` (stiff contacts: feed-forward of ``f_d`` plus PI on the
            force error), or ``"auto"`` (force law when the believed contact is
            stiffer than the arm's position loop along the normal).
    """

    name: ClassVar[str] = ""
    #: False for ``none``: the controller then behaves as without identifier.
    active: ClassVar[bool] = True
    #: Rate (m/s) and acceleration (m/s^2) of the surface's penetration offset that the
    #: controller feeds forward (a tracked moving surface, :mod:`ttcaf_pin.estimation.tracking`).
    surface_rate: float = 0.0
    surface_accel: float = 0.0

    def __init__(
        self,
        source: str = "momentum",
        forgetting: float = 0.9995,
        gain: float = 20.0,
        prior_weight: float = 1e-3,
        trust_samples: int = 1000,
        trust_tolerance: float = 0.005,
        outlier_sigma: float = 5.0,
        stiffness_bounds=(0.1, 10.0),
        feedforward: str = "model",
        k_i: float = 30.0,
        time_constant: float = 0.3,
        search_rate: float = 5e-3,
        law: str = "auto",
    ):
        own = "identification"
        self.source = choice(own, "source", source, SOURCES)
        self.forgetting = positive(own, "forgetting", forgetting)
        if self.forgetting > 1.0:
            raise ConfigurationError(f"{own}: forgetting must be in (0, 1], got {forgetting!r}")
        self.gain = positive(own, "gain", gain)
        self.prior_weight = nonnegative(own, "prior_weight", prior_weight)
        if isinstance(trust_samples, bool) or int(trust_samples) != trust_samples:
            raise ConfigurationError(
                f"{own}: trust_samples must be an integer, got {trust_samples!r}"
            )
        self.trust_samples = int(positive(own, "trust_samples", trust_samples))
        self.trust_tolerance = positive(own, "trust_tolerance", trust_tolerance)
        self.outlier_sigma = positive(own, "outlier_sigma", outlier_sigma)
        try:
            lo, hi = (float(x) for x in stiffness_bounds)
        except (TypeError, ValueError):
            raise ConfigurationError(
                f"{own}: stiffness_bounds must be [lo, hi], got {stiffness_bounds!r}"
            ) from None
        if not (0.0 < lo < 1.0 < hi and math.isfinite(hi)):
            raise ConfigurationError(
                f"{own}: stiffness_bounds must satisfy 0 < lo < 1 < hi, got {stiffness_bounds!r}"
            )
        self.stiffness_bounds = (lo, hi)
        self.feedforward = choice(own, "feedforward", feedforward, FEEDFORWARDS)
        self.k_i = nonnegative(own, "k_i", k_i)
        self.time_constant = positive(own, "time_constant", time_constant)
        self.search_rate = nonnegative(own, "search_rate", search_rate)
        self.law = choice(own, "law", law, LAWS)
        self.trusted = False
        self.t_trusted: float | None = None
        self.contact = False
        #: Consecutive samples without contact (the controller's contact search reads it).
        self.lost_samples = 0

    def move_prior(self, shift: float) -> None:
        """Move the prior's surface by ``shift`` m (what a contact search took); no-op here."""
        return None

    def params(self) -> dict:
        return {
            "source": self.source,
            "forgetting": self.forgetting,
            "gain": self.gain,
            "prior_weight": self.prior_weight,
            "trust_samples": self.trust_samples,
            "trust_tolerance": self.trust_tolerance,
            "outlier_sigma": self.outlier_sigma,
            "stiffness_bounds": list(self.stiffness_bounds),
            "feedforward": self.feedforward,
            "k_i": self.k_i,
            "time_constant": self.time_constant,
            "search_rate": self.search_rate,
            "law": self.law,
        }

    def __repr__(self) -> str:
        return f"{type(self).__name__}(source={self.source!r})"

    @abstractmethod
    def reset(self, robot: Robot, plane: Plane, belief: ContactModel, dt: float, hints) -> None:
        """Prepare for a run (``plane``, ``belief``: what the controller believes)."""

    @abstractmethod
    def update(self, t, terms, v, tau_prev, f_hat, f_measured) -> None:
        """Take one sample (``terms`` at the measured state, ``tau_prev`` applied over the
        last period, ``f_hat`` the controller's last estimate, ``f_measured`` or None)."""

    @abstractmethod
    def force(self, d: float, v: float = 0.0) -> float:
        """Law in use: normal force (N) at penetration ``d`` (m, believed plane), rate ``v``."""

    @abstractmethod
    def slope(self, d: float) -> float:
        """``dF/dd`` at ``(d, 0)`` (N/m), > 0."""

    def inverse(self, f: float, d0: float | None = None, v: float = 0.0) -> float:
        """Penetration ``d`` (m) with ``F(d, v) = f`` (Newton from ``d0``)."""
        d = self.belief.penetration_for(max(f, 0.0)) if d0 is None else d0
        for _ in range(8):
            k = self.slope(d)
            step = (f - self.force(d, v)) / k
            d += step
            if abs(step) < 1e-13:
                break
        return d

    def estimates(self) -> dict:
        """Current estimates: stiffness (N/m), surface_offset (m), exponent, damping
        (N s/m), residual (N), trusted."""
        return {
            "stiffness": math.nan,
            "surface_offset": math.nan,
            "exponent": math.nan,
            "damping": math.nan,
            "residual": math.nan,
            "trusted": bool(self.trusted),
        }

    # Logging: preallocated arrays, one row per sample.
    LOG_FIELDS = ("stiffness", "surface_offset", "exponent", "damping", "residual", "trusted")
    #: Rows between two evaluations of :meth:`estimates` by :meth:`recorder`.
    RECORD_EVERY: ClassVar[int] = 10

    def native_support(self) -> str | None:
        """``None`` when the compiled loop computes this identifier (after :meth:`reset`),
        else why not (naming it). Only the built-in fits have a compiled form
        (:mod:`~.native_form`)."""
        return f"identifier {self.name!r} ({type(self).__name__}) has no compiled form"

    def native_spec(self) -> dict:
        """What the compiled loop reads (after :meth:`reset`; see :meth:`native_support`)."""
        raise ConfigurationError(f"the compiled loop does not cover {self.native_support()}")

    def native_write_back(self, state: dict) -> None:
        """Take the state the compiled loop ends with (``native_spec``'s carried part)."""
        raise ConfigurationError(f"the compiled loop does not cover {self.native_support()}")

    def recorder(self, n: int, every: int | None = None):
        """``(arrays, record)``: ``record(k)`` stores :meth:`estimates` into row ``k``,
        and ``id_force`` (N, NaN until trusted): the identified law's normal force at
        the measured penetration and rate, every sample.

        The estimates are evaluated every ``every`` samples and at the last one
        (held in between): logging stays off the control's cost (``every`` defaults to
        :attr:`RECORD_EVERY`).
        """
        every = self.RECORD_EVERY if every is None else int(every)
        arrays = {f"id_{k}": np.full(n, np.nan) for k in self.LOG_FIELDS}
        arrays["id_trusted"] = np.zeros(n, dtype=bool)
        arrays["id_force"] = np.full(n, np.nan)  # every sample: the estimate the law uses
        force = arrays["id_force"]
        last = {}

        def record(k: int) -> None:
            if k % every == 0 or k == n - 1 or not last:
                last.clear()
                last.update(self.estimates())
            for key, val in last.items():
                arrays[f"id_{key}"][k] = val
            if self.trusted:
                force[k] = max(self.force(self.d_meas, self.v_meas), 0.0)

        return arrays, record


#: Contact identifiers by registry name (a :class:`~ttcaf_pin.registry.Registry`).
IDENTIFIERS: Registry[ContactIdentifier] = Registry("identifier", ContactIdentifier)

_I = TypeVar("_I", bound=type)


def register_identifier(cls: _I | None = None, *, replace: bool = False) -> Any:
    """Class decorator: add a :class:`ContactIdentifier` subclass to :data:`IDENTIFIERS`.

    ``@register_identifier`` or ``@register_identifier(replace=True)`` (to
    replace a name registered by another class on purpose).

    Raises:
        ConfigurationError: Not a concrete subclass, no ``name``, or the name is
            taken by another class and ``replace`` is False.
    """
    return IDENTIFIERS.register(cls, replace=replace)


def resolve_identifier(name: str) -> type[ContactIdentifier]:
    """The identifier class of a registered name or an import path ``"package.module:Class"``.

    Raises:
        UnknownName: Unknown name (lists the registered ones), or a module or
            attribute of an import path that cannot be imported.
        ConfigurationError: An import path to something that is not a concrete
            :class:`ContactIdentifier` subclass.
    """
    return IDENTIFIERS.resolve(name)


def make_identifier(name: str, **params: Any) -> ContactIdentifier:
    """Build an identifier by registered name (``none``, ``linear``, ``hunt-crossley``, ``auto``,
    ``track``) or import path, e.g. ``make_identifier("linear", forgetting=0.999)``.

    Raises:
        UnknownName: Unknown ``name`` (lists the registered ones).
        ConfigurationError: Unknown parameter (lists the valid ones) or invalid value.
    """
    return IDENTIFIERS.build(name, **params)


def available_identifiers() -> list[str]:
    """Registered identifier names."""
    return list(IDENTIFIERS)


@register_identifier
class NoIdentifier(ContactIdentifier):
    """No identification: the belief, never trusted (the controller ignores it)."""

    name: ClassVar[str] = "none"
    active: ClassVar[bool] = False

    def reset(self, robot, plane, belief, dt, hints) -> None:
        self.belief = belief
        self.trusted = False

    def update(self, t, terms, v, tau_prev, f_hat, f_measured) -> None:
        return None

    def force(self, d, v=0.0):
        return self.belief.normal_force(d, v)

    def slope(self, d):
        return self.belief.stiffness(d)
