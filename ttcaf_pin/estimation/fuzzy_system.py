"""Zero-order Takagi-Sugeno fuzzy systems with Gaussian sets (the TTCAF estimator's core).

The paper's fuzzy system (docs/theory.md, *The fuzzy estimator*): ``n`` inputs, each with a few
Gaussian sets ``mu(x) = exp(-((x - c) / sigma)^2)``; one rule per element of
the full grid of sets (``N = prod_i n_i`` rules); singleton fuzzifier,
product inference and centre-average defuzzifier, so that

    zeta_L(x) = prod_i mu_{i,L_i}(x_i) / sum_L' prod_i mu_{i,L'_i}(x_i)
    y(x)      = zeta(x)^T phi

with ``phi`` the rule consequents (the adapted parameters of the estimator).

Rules are ordered like ``itertools.product`` over the inputs' sets (C order,
last input fastest): for the paper's ``(delta, delta_dot)`` system rule
``L = 5 i_delta + i_delta_dot``. :attr:`FuzzySystem.rule_labels` lists them.

Numerics: with a full grid, the normaliser factors,
``sum_L prod_i mu_i = prod_i sum_j mu_ij``, so ``zeta`` is the outer product
of the per-input normalised memberships. Each of those is computed in the log
domain (``-((x - c)/sigma)^2``, minus its maximum, ``exp``, normalise), which is
the same as doing it on the whole grid (the grid maximum is the sum of the
per-input maxima) and gives exactly the textbook value when nothing
underflows. Far outside the sets, where every firing strength would
underflow to 0 and the textbook formula gives 0/0, the result stays a finite
convex combination (it tends to the nearest rule).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigurationError, UnknownName
from ..validate import finite, positive
from .fuzzy_rules import PAPER_DELTA_LABELS, PAPER_RATE_LABELS, RuleTable

__all__ = [
    "GaussianSet",
    "FuzzyInput",
    "FuzzySystem",
    "paper_fuzzy_system",
]


@dataclass(frozen=True)
class GaussianSet:
    """A Gaussian fuzzy set ``mu(x) = exp(-((x - center) / sigma)^2)``.

    Note the paper's width convention: ``sigma`` here is ``sqrt(2)`` times
    the standard deviation of the equivalent normal density.

    Args:
        label: Linguistic label (``"VS"``, ``"NM"``, ...).
        center: Centre ``c`` (units of the input).
        sigma: Width (> 0, units of the input).
    """

    label: str
    center: float
    sigma: float

    def __post_init__(self):
        if not isinstance(self.label, str) or not self.label:
            raise ConfigurationError(
                f"GaussianSet: label must be a non-empty string, got {self.label!r}"
            )
        own = f"GaussianSet {self.label!r}"
        c, s = finite(own, "center", self.center), positive(own, "sigma", self.sigma)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "sigma", s)

    def mu(self, x):
        """Membership of ``x`` (scalar or array), in [0, 1]."""
        z = (np.asarray(x, dtype=float) - self.center) / self.sigma
        out = np.exp(-(z * z))
        return float(out) if out.ndim == 0 else out


class FuzzyInput:
    """One input variable of a fuzzy system and its Gaussian sets.

    Args:
        name: Input name (``"delta"``, ``"delta_dot"``, ...).
        sets: Its :class:`GaussianSet` s, labels unique.

    Attributes:
        name, sets, labels (tuple), centers (array), sigmas (array).
    """

    def __init__(self, name: str, sets: Sequence[GaussianSet]):
        if not isinstance(name, str) or not name:
            raise ConfigurationError(f"FuzzyInput: name must be a non-empty string, got {name!r}")
        sets = tuple(sets)
        if not sets:
            raise ConfigurationError(f"FuzzyInput {name!r}: needs at least one set")
        for s in sets:
            if not isinstance(s, GaussianSet):
                raise ConfigurationError(
                    f"FuzzyInput {name!r}: sets must be GaussianSet, got {s!r}"
                )
        labels = tuple(s.label for s in sets)
        dup = sorted({lb for lb in labels if labels.count(lb) > 1})
        if dup:
            raise ConfigurationError(f"FuzzyInput {name!r}: duplicate labels {dup}")
        self.name = name
        self.sets = sets
        self.labels = labels
        self.centers = np.array([s.center for s in sets])
        self.sigmas = np.array([s.sigma for s in sets])
        self.centers.flags.writeable = False
        self.sigmas.flags.writeable = False

    @classmethod
    def evenly(
        cls,
        name: str,
        lo: float,
        hi: float,
        labels: Sequence[str],
        width_ratio: float,
    ) -> FuzzyInput:
        """Sets with centres evenly spaced over ``[lo, hi]`` and ``sigma = width_ratio * spacing``.

        With a single label the centre is ``(lo + hi) / 2`` and
        ``sigma = width_ratio * (hi - lo)``.

        Raises:
            ConfigurationError: ``hi <= lo``, non-finite bounds, no labels or
                ``width_ratio <= 0``.
        """
        labels = tuple(labels)
        lo_f, hi_f, w = float(lo), float(hi), float(width_ratio)
        if not (math.isfinite(lo_f) and math.isfinite(hi_f)) or hi_f <= lo_f:
            raise ConfigurationError(
                f"FuzzyInput {name!r}: need finite lo < hi, got lo={lo!r}, hi={hi!r}"
            )
        if not (math.isfinite(w) and w > 0.0):
            raise ConfigurationError(
                f"FuzzyInput {name!r}: width_ratio must be > 0, got {width_ratio!r}"
            )
        if not labels:
            raise ConfigurationError(f"FuzzyInput {name!r}: needs at least one label")
        if len(labels) == 1:
            return cls(name, [GaussianSet(labels[0], 0.5 * (lo_f + hi_f), w * (hi_f - lo_f))])
        centers = np.linspace(lo_f, hi_f, len(labels))
        sigma = w * (hi_f - lo_f) / (len(labels) - 1)
        return cls(name, [GaussianSet(lb, float(c), sigma) for lb, c in zip(labels, centers)])

    def index(self, label: str) -> int:
        """Position of ``label`` among the sets.

        Raises:
            UnknownName: Not a label of this input (lists the valid ones).
        """
        try:
            return self.labels.index(label)
        except ValueError:
            raise UnknownName(f"label of input {self.name!r}", label, self.labels) from None

    def memberships(self, x: float) -> np.ndarray:
        """``mu_j(x)`` of every set (n_sets,), plain (may underflow to 0 far away)."""
        z = (float(x) - self.centers) / self.sigmas
        return np.exp(-(z * z))

    def __len__(self) -> int:
        return len(self.sets)

    def __repr__(self) -> str:
        sets = ", ".join(f"{s.label}({s.center:.4g}, {s.sigma:.4g})" for s in self.sets)
        return f"FuzzyInput({self.name!r}, [{sets}])"


class FuzzySystem:
    """Full-grid zero-order Sugeno system: product inference, centre-average defuzzifier.

    Args:
        inputs: The :class:`FuzzyInput` s (at least one; the paper uses two).
            Names must be unique.

    Attributes:
        inputs: The inputs, in order.
        input_names: Their names.
        n_inputs: Number of inputs.
        n_rules: ``N = prod_i len(inputs[i])``.
        rule_labels: ``[(label_0, label_1, ...), ...]`` per rule, rule order.
    """

    def __init__(self, inputs: Sequence[FuzzyInput]):
        inputs = tuple(inputs)
        if not inputs:
            raise ConfigurationError("FuzzySystem: needs at least one input")
        for inp in inputs:
            if not isinstance(inp, FuzzyInput):
                raise ConfigurationError(f"FuzzySystem: inputs must be FuzzyInput, got {inp!r}")
        names = [i.name for i in inputs]
        if len(set(names)) != len(names):
            raise ConfigurationError(f"FuzzySystem: duplicate input names {names}")
        self.inputs = inputs
        self.input_names = tuple(names)
        self.n_inputs = len(inputs)
        self.sizes = tuple(len(i) for i in inputs)
        self.n_rules = int(np.prod(self.sizes))
        self.rule_labels = list(itertools.product(*(i.labels for i in inputs)))
        # Hot-path constants, padded to an (n_inputs x max_sets) layout; padded
        # entries get an infinite distance (membership exactly 0).
        width = max(self.sizes)
        self._C = np.zeros((self.n_inputs, width))
        self._W = np.zeros((self.n_inputs, width))
        pad = np.zeros((self.n_inputs, width))
        for i, inp in enumerate(inputs):
            n = len(inp)
            self._C[i, :n] = inp.centers
            self._W[i, :n] = 1.0 / inp.sigmas
            pad[i, n:] = np.inf
        self._ragged = bool(np.any(np.isinf(pad)))
        self._pad = pad if self._ragged else None
        # Flat positions of the real rules in the padded grid (ragged case only).
        grid = np.arange(width**self.n_inputs).reshape((width,) * self.n_inputs)
        self._take = grid[tuple(slice(0, n) for n in self.sizes)].ravel() if self._ragged else None
        self._two = self.n_inputs == 2
        self._c_lists = [[float(c) for c in inp.centers] for inp in self.inputs]
        self._w_lists = [[1.0 / float(sg) for sg in inp.sigmas] for inp in self.inputs]
        # (centre, 1 / sigma) pairs per input, for memberships (no zip per call)
        self._cw = [list(zip(cs, ws)) for cs, ws in zip(self._c_lists, self._w_lists)]

    @property
    def full_2d_grid(self) -> bool:
        """True for two inputs whose rules fill the grid (``phi`` reshapes to n0 x n1)."""
        return self._two and not self._ragged

    # ---------------------------------------------------------------- basis
    def basis(self, x, out: np.ndarray | None = None) -> np.ndarray:
        """Fuzzy basis functions ``zeta(x)`` (N,): nonnegative, summing to 1.

        Per input: squared scaled distances ``((x_i - c) / sigma)^2``, minus
        their minimum, ``exp(-.)``, normalised; ``zeta`` is their outer
        product (see the module docstring). About ten numpy calls.

        Args:
            x: One input vector (n_inputs,).
            out: Optional (N,) array to write into.

        Returns:
            ``zeta`` (a new array, or ``out``). Always finite for finite ``x``,
            however far from the sets.
        """
        d = np.subtract(np.asarray(x, dtype=float).reshape(-1, 1), self._C)
        d *= self._W
        d *= d
        if self._ragged:
            d += self._pad
        np.subtract(d.min(axis=1, keepdims=True), d, out=d)  # log mu - max log mu
        np.exp(d, out=d)
        d /= d.sum(axis=1, keepdims=True)
        if self._two:
            z = np.multiply.outer(d[0], d[1]).ravel()
        else:
            z = d[0]
            for row in d[1:]:
                z = np.multiply.outer(z, row).ravel()
        if self._ragged:
            z = z[self._take]
        if out is None:
            return z
        out[:] = z
        return out

    def memberships(self, x) -> list[np.ndarray]:
        """Per-input normalised memberships ``mu_i / sum(mu_i)``, one array per input.

        ``zeta`` is their outer product (full grid): the 1 kHz estimator keeps
        them factored (``zeta^T phi = a^T Phi b`` for two inputs) instead of
        forming 25 products. Plain float arithmetic: for five sets per input
        this is several times faster than numpy calls; same log-domain
        safety as :meth:`basis`.
        """
        out = []
        exp, array = math.exp, np.array
        for xi, cw in zip(x, self._cw):
            xi = float(xi)
            d = [((xi - c) * w) ** 2 for c, w in cw]
            m = min(d)
            e = [exp(m - di) for di in d]
            tot = sum(e)
            out.append(array([ei / tot for ei in e]))
        return out

    def basis_many(self, X) -> np.ndarray:
        """``zeta`` for many inputs at once: ``X`` (k, n_inputs) -> (k, N), same values as basis."""
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.n_inputs:
            raise ConfigurationError(
                f"basis_many: X must be (k, {self.n_inputs}), got shape {X.shape}"
            )
        k = X.shape[0]
        d = (X[:, :, None] - self._C) * self._W
        d *= d
        if self._ragged:
            d += self._pad
        d -= d.min(axis=2, keepdims=True)
        d = np.exp(-d)
        d /= d.sum(axis=2, keepdims=True)
        z = d[:, 0, :]
        for i in range(1, self.n_inputs):
            z = (z[:, :, None] * d[:, i, None, :]).reshape(k, -1)
        if self._ragged:
            z = z[:, self._take]
        return z

    def output(self, x, phi) -> np.ndarray | float:
        """``zeta(x)^T phi``: a float for ``phi`` (N,), an (m,) array for ``phi`` (N, m)."""
        phi = np.asarray(phi, dtype=float)
        if phi.shape[0] != self.n_rules:
            raise ConfigurationError(
                f"output: phi must have {self.n_rules} rows (one per rule), got shape {phi.shape}"
            )
        y = self.basis(x) @ phi
        return float(y) if np.ndim(y) == 0 else y

    # ---------------------------------------------------------- consequents
    def consequents_from_table(
        self,
        table: RuleTable | Mapping[tuple[str, ...], str],
        label_values: Mapping[str, float],
    ) -> np.ndarray:
        """Initial consequents ``phi`` (N,) from a rule base and a label -> value map.

        Args:
            table: A :class:`RuleTable` whose two inputs are this system's
                inputs (by name, any order), or a mapping
                ``{(label per input, in input order): output label}`` covering
                every rule of the grid.
            label_values: Value of each output label (e.g. N).

        Raises:
            ConfigurationError: The table does not fit the inputs or misses a rule.
            UnknownName: An output label with no value (lists the labels that have one).
        """
        if isinstance(table, RuleTable):
            rules = table.as_rules(self.input_names)
        else:
            rules = dict(table)
        phi = np.empty(self.n_rules)
        for L, ante in enumerate(self.rule_labels):
            if ante not in rules:
                raise ConfigurationError(
                    f"rule table has no rule for {dict(zip(self.input_names, ante))}"
                )
            out_label = rules[ante]
            if out_label not in label_values:
                raise UnknownName("output label", out_label, list(label_values))
            phi[L] = float(label_values[out_label])
        return phi

    def rule_index(self, **labels: str) -> int:
        """Index of the rule with these antecedent labels.

        Example: ``system.rule_index(delta="VL", delta_dot="NS")``.
        """
        if set(labels) != set(self.input_names):
            raise ConfigurationError(
                f"rule_index needs one label per input {list(self.input_names)}, "
                f"got {sorted(labels)}"
            )
        idx = 0
        for inp in self.inputs:
            idx = idx * len(inp) + inp.index(labels[inp.name])
        return idx

    def __repr__(self) -> str:
        return f"FuzzySystem({list(self.input_names)}, sizes={self.sizes}, n_rules={self.n_rules})"


def paper_fuzzy_system(
    delta_max: float,
    v_max: float,
    width_delta: float = 0.6,
    width_v: float = 0.7,
) -> FuzzySystem:
    """The paper's 5 x 5 layout (its Fig. 4 is lost; evenly spaced centres, docs/theory.md).

    Inputs, in this order: ``delta`` (m) with VS, S, M, L, VL over
    ``[0, delta_max]`` and ``delta_dot`` (m/s) with NM, NS, ZE, PS, PM over
    ``[-v_max, v_max]``; ``sigma = width * spacing`` per input. Example:
    ``delta_max = 10 mm``, ``v_max = 20 mm/s`` gives centres 0, 2.5, ..., 10 mm,
    sigma 1.5 mm and -20, -10, ..., 20 mm/s, sigma 7 mm/s.

    Raises:
        ConfigurationError: Non-positive ``delta_max``, ``v_max`` or widths.
    """
    for nm, val in (("delta_max", delta_max), ("v_max", v_max)):
        if not (isinstance(val, (int, float, np.floating)) and math.isfinite(val) and val > 0):
            raise ConfigurationError(f"paper_fuzzy_system: {nm} must be > 0, got {val!r}")
    return FuzzySystem(
        [
            FuzzyInput.evenly("delta", 0.0, delta_max, PAPER_DELTA_LABELS, width_delta),
            FuzzyInput.evenly("delta_dot", -v_max, v_max, PAPER_RATE_LABELS, width_v),
        ]
    )
