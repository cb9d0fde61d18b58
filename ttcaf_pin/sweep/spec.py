"""The sweep file: parsing, validation and the list of variants (nothing runs here)."""

from __future__ import annotations

import copy
import difflib
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

from ..control.presets import default_estimator_of
from ..exceptions import ScenarioError

__all__ = [
    "SWEEP_KEYS",
    "MODES",
    "SweepSpec",
    "Variant",
    "canonical_json",
    "load_sweep",
    "variant_hash",
]

SWEEP_KEYS = ("base", "mode", "set", "axes")
MODES = ("product", "zip")


# ------------------------------------------------------------------ hashing
def canonical_json(d: dict) -> str:
    """The canonical text of a scenario dict (sorted keys, no spaces)."""
    return json.dumps(d, sort_keys=True, separators=(",", ":"), allow_nan=False)


def variant_hash(scenario: dict) -> str:
    """Stable 16-hex-digit key of a scenario dict (same on every machine)."""
    return hashlib.sha256(canonical_json(scenario).encode()).hexdigest()[:16]


@dataclass
class Variant:
    """One point of the sweep: its axis values and its full scenario dict."""

    axes: dict
    scenario: dict
    key: str
    seed: int | None = None  # set when derived from the variant


def _raw(exc: ScenarioError) -> str:
    """The message of a ScenarioError without its ``key ... in FILE:`` prefix."""
    msg = str(exc)
    where = []
    if exc.key:
        where.append(f"key {exc.key!r}")
    if exc.file:
        where.append(f"in {exc.file}")
    prefix = " ".join(where) + ": " if where else ""
    return msg[len(prefix) :] if prefix and msg.startswith(prefix) else msg


def _flatten(table: dict, prefix: str, is_leaf) -> dict:
    """``{"a": {"b": 1}}`` -> ``{"a.b": 1}`` (unquoted dotted TOML keys make tables)."""
    out = {}
    for k, v in table.items():
        full = f"{prefix}{k}"
        if isinstance(v, dict) and not is_leaf(v):
            out.update(_flatten(v, full + ".", is_leaf))
        else:
            out[full] = v
    return out


def _is_generator(v: dict) -> bool:
    return bool(v) and set(v) <= {"range", "linspace"}


def _axis_values(key: str, spec, file) -> list:
    def fail(msg):
        raise ScenarioError(msg, key=f"axes.{key}", file=file)

    shape = (
        "expected a list of values, { range = [start, stop(, step)] } "
        "or { linspace = [start, stop, num]}"
    )
    if isinstance(spec, list):
        if not spec:
            fail("an axis needs at least one value")
        return list(spec)
    if not (isinstance(spec, dict) and len(spec) == 1 and _is_generator(spec)):
        fail(f"{shape}, got {spec!r}")
    (kind, args), = spec.items()  # fmt: skip
    if not isinstance(args, list) or not all(
        isinstance(a, int | float) and not isinstance(a, bool) for a in args
    ):
        fail(f"{kind} takes a list of numbers, got {args!r}")
    if kind == "range":
        if not (2 <= len(args) <= 3) or not all(isinstance(a, int) for a in args):
            fail(f"range takes 2 or 3 integers [start, stop(, step)], got {args!r}")
        if len(args) == 3 and args[2] == 0:
            fail("range step must not be 0")
        vals = list(range(*args))
    else:
        if len(args) != 3 or not isinstance(args[2], int) or args[2] < 1:
            fail(f"linspace takes [start, stop, num] with an integer num >= 1, got {args!r}")
        a, b, n = float(args[0]), float(args[1]), args[2]
        if not (math.isfinite(a) and math.isfinite(b)):
            fail(f"linspace bounds must be finite, got {args!r}")
        vals = [a] if n == 1 else [a + (b - a) * i / (n - 1) for i in range(n)]
    if not vals:
        fail(f"{kind} {args!r} gives no values")
    return vals


@dataclass
class SweepSpec:
    """A validated sweep file (see the module docstring)."""

    base: str = "paper"
    axes: dict = field(default_factory=dict)
    mode: str = "product"
    set: dict = field(default_factory=dict)
    file: str | None = None

    @classmethod
    def from_toml(cls, path) -> SweepSpec:
        from ..scenario import read_toml

        return cls.from_dict(read_toml(path, "sweep"), file=str(path))

    @classmethod
    def from_dict(cls, data: dict, file: str | None = None) -> SweepSpec:
        if not isinstance(data, dict):
            raise ScenarioError(f"expected a table, got {data!r}", file=file)
        for k in data:
            if k not in SWEEP_KEYS:
                close = difflib.get_close_matches(k, SWEEP_KEYS, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                raise ScenarioError(
                    f"unknown sweep key{hint}; valid keys: {', '.join(SWEEP_KEYS)}",
                    key=k,
                    file=file,
                )
        if "base" not in data:
            raise ScenarioError('missing required key (a scenario file or "paper")', "base", file)
        base = data["base"]
        if not isinstance(base, str) or not base:
            raise ScenarioError(f"expected a file name or 'paper', got {base!r}", "base", file)
        mode = data.get("mode", "product")
        if mode not in MODES:
            raise ScenarioError(f"expected one of {', '.join(MODES)}, got {mode!r}", "mode", file)
        raw_axes = data.get("axes")
        if not isinstance(raw_axes, dict) or not raw_axes:
            raise ScenarioError("a sweep needs an [axes] table with at least one key", "axes", file)
        axes = {
            k: _axis_values(k, v, file)
            for k, v in _flatten(raw_axes, "", _is_generator).items()
        }  # fmt: skip
        fixed = data.get("set", {})
        if not isinstance(fixed, dict):
            raise ScenarioError(f"expected a table [set], got {fixed!r}", "set", file)
        fixed = _flatten(fixed, "", lambda v: False)
        both = sorted(set(fixed) & set(axes))
        if both:
            raise ScenarioError("both an axis and in [set]", key=both[0], file=file)
        if mode == "zip":
            lens = {k: len(v) for k, v in axes.items()}
            if len(set(lens.values())) > 1:
                raise ScenarioError(
                    "mode 'zip' needs axes of equal length, got "
                    + ", ".join(f"{k}: {n}" for k, n in lens.items()),
                    key="axes",
                    file=file,
                )
        return cls(base=base, axes=axes, mode=mode, set=fixed, file=file)

    # ------------------------------------------------------------ variants
    def _base_scenario(self):
        from ..scenario import Scenario, paper_scenario

        if self.base == "paper":
            return paper_scenario(), False
        p = Path(self.base)
        if not p.is_absolute():
            p = (Path(self.file).parent if self.file else Path.cwd()) / p
        sc = Scenario.from_toml(p)
        return sc, "seed" in sc.simulation

    def _fail(self, exc: ScenarioError, what: str) -> ScenarioError:
        return ScenarioError(f"{_raw(exc)} ({what})", key=exc.key, file=self.file)

    def _culprit(self, key: str | None, point: dict) -> str:
        """Which axis (or [set] entry) an error in a variant comes from."""

        def related(k):
            return key is not None and (k == key or k.startswith(key + ".")
                                        or key.startswith(k + "."))  # fmt: skip

        for k, v in point.items():
            if related(k):
                return f"axis {k!r} = {v!r}"
        for k, v in self.set.items():
            if related(k):
                return f"[set] {k!r} = {v!r}"
        return "variant " + ", ".join(f"{k} = {v!r}" for k, v in point.items())

    def count(self) -> int:
        """Number of variants, without building them."""
        lens = [len(v) for v in self.axes.values()]
        if not lens:
            return 1
        return min(lens) if self.mode == "zip" else math.prod(lens)

    def points(self) -> list[dict]:
        """The axis values of every variant, in order (first axis slowest)."""
        keys = list(self.axes)
        if self.mode == "zip":
            combos = zip(*self.axes.values())
        else:
            combos = itertools.product(*self.axes.values())
        return [dict(zip(keys, c)) for c in combos]

    def variants(self) -> list[Variant]:
        """Every variant, validated as a scenario (nothing runs).

        Raises:
            ScenarioError: naming the key and the sweep file (or the base
                scenario file, for an error in the base itself).
        """
        from ..scenario import Scenario, set_dotted

        base_sc, base_seed = self._base_scenario()
        base = base_sc.to_dict()
        r = base["robot"]
        if "urdf" in r:
            r["urdf"] = base_sc.resolve_path(r["urdf"])
        if "package_dirs" in r:
            r["package_dirs"] = [base_sc.resolve_path(p) for p in r["package_dirs"]]
        base_ctrl = base.get("controller", {}).get("type", "ttcaf")
        swept = set(self.axes) | set(self.set)
        est_given = any(k == "estimator" or k.startswith("estimator.") for k in swept)
        base_est = base.get("estimator", {}).get("type") or default_estimator_of(base_ctrl)
        seed_given = base_seed or "simulation.seed" in swept
        out = []
        for point in self.points():
            d = copy.deepcopy(base)
            try:
                for k, v in {**self.set, **point}.items():
                    set_dotted(d, k, copy.deepcopy(v))
            except ScenarioError as exc:
                raise self._fail(exc, "not a scenario key") from None
            ctrl = d.get("controller")
            ctrl = ctrl.get("type", "ttcaf") if isinstance(ctrl, dict) else base_ctrl
            if ctrl != base_ctrl and not est_given and default_estimator_of(ctrl) != base_est:
                d["estimator"] = {}  # another estimator: its own defaults, not the base's
            try:
                sc = Scenario.from_dict(d, file=None)
            except ScenarioError as exc:
                raise self._fail(exc, self._culprit(exc.key, point)) from None
            d = sc.to_dict()
            seed = None
            sim = d.get("simulation", {})
            if not seed_given and (sim.get("q_noise", 0) > 0 or sim.get("v_noise", 0) > 0):
                seed = int(variant_hash(d)[:8], 16)
                d.setdefault("simulation", {})["seed"] = seed
            out.append(Variant(axes=point, scenario=d, key=variant_hash(d), seed=seed))
        return out


def load_sweep(spec_or_path) -> SweepSpec:
    """A :class:`SweepSpec`, a dict with the sweep-file layout, or a path."""
    if isinstance(spec_or_path, SweepSpec):
        return spec_or_path
    if isinstance(spec_or_path, dict):
        return SweepSpec.from_dict(spec_or_path)
    return SweepSpec.from_toml(spec_or_path)
