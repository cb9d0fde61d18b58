"""The :class:`Scenario`: one contact task as validated tables, read from and written to TOML.

Its methods are the entry points of the other modules of the package:
:meth:`Scenario.check` (:mod:`~ttcaf_pin.scenario.validate`),
:meth:`Scenario.build` (:mod:`~ttcaf_pin.scenario.build`) and
:meth:`Scenario.run` (:mod:`~ttcaf_pin.scenario.run`).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path

from ..sim.result import Result
from . import build as _build
from . import run as _run
from . import validate as _validate
from .calibration import Calibration
from .tomlio import read_toml, set_dotted, to_toml

__all__ = ["Scenario"]


@dataclass
class Scenario:
    """One contact task, as validated data (the TOML tables, normalised).

    Build with :meth:`from_toml`, :meth:`from_dict`, :func:`paper_scenario`,
    or directly from the section dicts. :meth:`run` builds the objects
    (robot, plane, contact model, reference, controller, estimator) and
    simulates.
    """

    name: str
    duration: float
    robot: dict
    surface: dict
    environment: dict
    task: dict
    controller: dict = field(default_factory=lambda: {"type": "ttcaf"})
    estimator: dict = field(default_factory=dict)
    simulation: dict = field(default_factory=dict)
    window: list | None = None
    plant: dict = field(default_factory=dict)  # plant error (the controller never sees it)
    calibration: dict = field(default_factory=dict)  # options of [task] calibrate
    file: str | None = None  # where it came from (for error messages and relative paths)
    belief: dict = field(default_factory=dict)  # [belief]: what the controller is told
    identification: dict | None = None  # [identification]; None: default (see build)
    hardware: dict = field(default_factory=dict)  # [hardware]: run on a robot (issue 24)

    # ------------------------------------------------------------ loading
    @classmethod
    def from_toml(cls, path) -> Scenario:
        """Read and validate a scenario file."""
        return cls.from_dict(read_toml(path, "scenario"), file=str(path))

    @classmethod
    def from_dict(cls, data: dict, file: str | None = None) -> Scenario:
        """Validate a dict with the TOML layout."""
        d = _validate.validate_table(copy.deepcopy(data), file)
        sc = cls(
            name=d.get("name", Path(file).stem if file else "scenario"),
            duration=d["duration"],
            robot=d["robot"],
            surface=d["surface"],
            environment=d["environment"],
            task=d["task"],
            controller=d.get("controller", {"type": "ttcaf"}),
            estimator=d.get("estimator", {}),
            simulation=d.get("simulation", {}),
            window=d.get("window"),
            plant=d.get("plant", {}),
            calibration=d.get("calibration", {}),
            file=file,
            belief=d.get("belief", {}),
            identification=d.get("identification"),
            hardware=d.get("hardware", {}),
        )
        sc.check()
        return sc

    def to_dict(self) -> dict:
        """The scenario as a dict with the TOML layout (defaults left out)."""
        out = {"name": self.name, "duration": self.duration}
        if self.window is not None:
            out["window"] = list(self.window)
        for k in ("robot", "surface", "environment", "task", "controller", "estimator"):
            out[k] = copy.deepcopy(getattr(self, k))
        if self.simulation:
            out["simulation"] = copy.deepcopy(self.simulation)
        for k in ("plant", "calibration"):
            if getattr(self, k):
                out[k] = copy.deepcopy(getattr(self, k))
        if self.belief:
            out["belief"] = copy.deepcopy(self.belief)
        if self.identification is not None:
            out["identification"] = copy.deepcopy(self.identification)
        if self.hardware:
            out["hardware"] = copy.deepcopy(self.hardware)
        return out

    def to_toml(self) -> str:
        """The scenario as TOML text (round-trips through :meth:`from_dict`)."""
        return to_toml(self.to_dict())

    def replace(self, **dotted) -> Scenario:
        """Copy with dotted keys changed, e.g. ``replace(**{"controller.type": "ttc"})``."""
        d = self.to_dict()
        for key, val in dotted.items():
            set_dotted(d, key, val)
        return Scenario.from_dict(d, file=self.file)

    # --------------------------------------------------------- validation
    def error(self, msg, key, cause: Exception | None = None):
        """A :class:`ScenarioError` naming ``key`` and the file
        (:func:`~ttcaf_pin.scenario.validate.scenario_error`)."""
        return _validate.scenario_error(self, msg, key, cause)

    def check(self) -> None:
        """Cheap checks of names and combinations (no robot loading)."""
        _validate.check_scenario(self)

    def identification_settings(self) -> dict:
        """The ``[identification]`` table in use.

        Default (no table): ``model = "track"`` on a moving plane (``[surface.motion]``),
        ``model = "auto"`` when the scenario has a ``[belief]``
        table and its controller uses a contact law (TTCAF, TTC, TTCA, SPR,
        TTCAF-fb): a scenario that says the controller is told something other
        than the truth gets the identification that corrects it. Otherwise
        ``"none"``: the paper preset and every scenario without a belief run the
        paper's law unchanged.
        """
        return _validate.identification_settings(self)

    # ------------------------------------------------------------ building
    def resolve_path(self, p: str) -> str:
        """A path of the file (``robot.urdf``, ...) resolved against the file's folder."""
        return _build.resolve_path(self, p)

    def build(self, *, progress: bool = False, on_note=None) -> _build.Built:
        """Build every object the run needs. Returns a :class:`~ttcaf_pin.scenario.build.Built`
        with ``robot``, ``plane``, ``contact``, ``belief``, ``task``, ``trajectory``,
        ``controller``, ``config``, ``q0`` (and the plant error: ``plant_error``,
        ``plant_model``, ``friction``); ``built["robot"]`` works as for a dict.

        Before the reference is planned, the memory of the run is estimated
        and a run above the limit is refused (:class:`ResourceLimit`, naming
        the limit and how to get under it). ``on_note(message)`` receives a
        rough time estimate when the run looks long (over a minute);
        ``progress`` shows a bar while planning (on a terminal).
        """
        return _build.build(self, progress=progress, on_note=on_note)

    def reference_mode(self, samples: int) -> str:
        """``"planned"`` or ``"streaming"``: ``task.reference``, with ``"auto"`` resolved
        for a run of ``samples`` control samples (:func:`~ttcaf_pin.reference.joint_reference`)."""
        return _build.reference_mode(self, samples)

    def _controller(self, robot, task, traj, q0, model_robot=None, joint_friction=None):
        """The controller (:func:`~ttcaf_pin.scenario.build.build_controller`)."""
        return _build.build_controller(self, robot, task, traj, q0, model_robot, joint_friction)

    def belief_plane(self, plane, robot=None, start=None):
        """The plane the controller is told (:func:`~ttcaf_pin.scenario.build.belief_plane`;
        ``robot`` and the path ``start`` give an unknown surface's initial guess)."""
        return _build.belief_plane(self, plane, robot, start)

    # ------------------------------------------------------------ running
    def user_gains(self) -> set[str]:
        """Dotted keys of the gains this scenario sets (the check refuses, never lowers, them)."""
        return _run.user_gains(self)

    def check_built(self, built: _build.Built, *, auto_lower: bool = True, inner: bool = True):
        """The pre-run check of :mod:`ttcaf_pin.check` on objects of :meth:`build`."""
        return _run.check_built(self, built, auto_lower=auto_lower, inner=inner)

    def preflight(self, b: _build.Built, on_note=None) -> list[str]:
        """Checks of built objects (:meth:`build`) before the first sample: the
        plant step (raises :class:`~ttcaf_pin.exceptions.UnstableStep`), a time
        estimate for ``on_note`` when the run looks long, and the warnings of
        :func:`~ttcaf_pin.scenario.preflight.scenario_warnings` (returned)."""
        return _run.preflight_warnings(self, b, on_note=on_note)

    def run(
        self, *, progress: bool = False, on_warning=None, on_note=None, check: bool = True
    ) -> Result:
        """Build, check and simulate; returns a :class:`~ttcaf_pin.simulation.Result`.

        The stability check of :mod:`ttcaf_pin.check` runs first unless ``check=False``
        (or ``simulation.check = false``): what it found is in ``metrics["check"]``, a
        default gain it lowered in ``metrics["warnings"]``; it raises
        :class:`~ttcaf_pin.exceptions.GainRefused` for an unstable gain the file sets.

        The warnings of :meth:`preflight` go to ``on_warning(message)`` before
        the simulation starts (when given) and into ``metrics["warnings"]``.
        Without ``on_warning``, every warning of the finished run (those and the
        run's own, e.g. "the run does not track") is also issued as a
        :class:`~ttcaf_pin.exceptions.RunWarning` through :mod:`warnings`.
        ``on_note(message)`` receives time estimates of long runs.
        """
        return _run.run(self, progress=progress, on_warning=on_warning, on_note=on_note,
                        check=check, stacklevel=3)  # fmt: skip

    def run_calibration(self, built: _build.Built | None = None) -> Calibration:
        """The free-space calibration phase before ``t = 0`` on this scenario's plant.

        :func:`~ttcaf_pin.scenario.calibration.calibrate` about the start pose; returns
        its :class:`~ttcaf_pin.scenario.calibration.Calibration`.
        """
        return _run.run_calibration(self, built)
