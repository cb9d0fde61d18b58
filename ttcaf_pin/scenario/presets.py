"""The paper preset (docs/theory.md, *The paper's scenario*) and loading a scenario by name."""

from __future__ import annotations

import os

from ..control.presets import CONTROLLERS
from ..estimation.fuzzy import PAPER_GAIN_RATIO
from .core import Scenario
from .tomlio import set_dotted

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib

__all__ = ["PAPER_TOML", "paper_scenario", "load_scenario"]

#: The paper preset, as a scenario file (docs/theory.md, *The paper's scenario*).
PAPER_TOML = """\
name = "paper"
duration = 20.0
[robot]
model = "planar-2link"
frame = "tip"
[surface]
point = [1.2, 0.0, 0.0]
normal = [-1.0, 0.0, 0.0]
[environment]
model = "spring"
stiffness = 86.9
[task]
start = [1.2, 0.0, 1.0]
end = [1.2, 0.0, 0.0]
period = 20.0
[task.force]
offset = 0.3
amplitude = 0.2
frequency = 1.0
[controller]
type = "ttcaf"
K = [100.0, 80.0]
Lambda = [1.0, 1.0]
rho_max = 1.0
[estimator]
type = "fuzzy"
gain_ratio = 11.507479861910241
"""


def load_scenario(spec: str | os.PathLike) -> Scenario:
    """``"paper"`` or a path to a scenario file."""
    if str(spec) == "paper":
        return paper_scenario()
    return Scenario.from_toml(spec)


def paper_scenario(controller: str = "ttcaf", force_frequency: float = 1.0, **dotted) -> Scenario:
    """The paper preset (docs/theory.md): planar-2link against the wall at x = 1.2 m.

    ``force_frequency = 0.5`` gives the paper's other reading, ``0.3 + 0.2 sin(pi t)``.
    Extra dotted keys override anything (``**{"simulation.control_rate": 500.0}``).
    """
    d = tomllib.loads(PAPER_TOML)
    d["controller"]["type"] = controller
    if controller != "ttcaf":
        d["estimator"] = {}
    d["task"]["force"]["frequency"] = float(force_frequency)
    for k, v in dotted.items():
        set_dotted(d, k, v)
    # The paper's adaptation gain, 1000 N/m on its 86.9 N/m beam, written as that
    # ratio (gain_ratio = 1000 / 86.9, times the believed secant stiffness: the
    # paper's 1000 to the last bit of the rule it was first computed with),
    # belongs to the fuzzy estimator whichever controller uses it.
    cls = CONTROLLERS.get(controller)
    etype = d["estimator"].get("type") or (cls.default_estimator if cls else None)
    if "estimator.gain_ratio" not in dotted:
        if etype == "fuzzy" and "estimator.gain" not in dotted:
            d["estimator"].setdefault("gain_ratio", PAPER_GAIN_RATIO)
        else:
            d["estimator"].pop("gain_ratio", None)
    return Scenario.from_dict(d, file=None)
