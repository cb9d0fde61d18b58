"""Errors raised by ttcaf-pin.

Every error says what was wrong and, where there is a finite set of valid
choices (robots, frames, controllers, ...), lists them. The CLI turns any
:class:`TTCAFError` into one ``error: ...`` line and exit code 2
(:class:`SimulationDiverged`: exit code 3).
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "TTCAFError",
    "RobotNotFound",
    "FrameNotFound",
    "URDFError",
    "ConfigurationError",
    "ScenarioError",
    "UnknownName",
    "UnreachablePath",
    "UnstableStep",
    "ResourceLimit",
    "GainRefused",
    "SimulationDiverged",
    "InvalidSample",
    "ReferenceEnded",
    "NotReady",
    "RunWarning",
]


def _choices(valid: Iterable[str], limit: int = 40) -> str:
    valid = list(valid)
    shown = ", ".join(valid[:limit])
    if len(valid) > limit:
        shown += f", ... ({len(valid) - limit} more)"
    return shown


def _did_you_mean(name, valid: list[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest valid names (difflib), or ``""``."""
    import difflib

    if not isinstance(name, str) or not valid:
        return ""
    by_lower = {}
    for v in valid:
        by_lower.setdefault(str(v).lower(), str(v))
    close = difflib.get_close_matches(name.lower(), list(by_lower), n=3, cutoff=0.6)
    if not close:
        return ""
    shown = " or ".join(repr(by_lower[c]) for c in close)
    return f"; did you mean {shown}?"


def _rebuild(cls: type, args: tuple, state: dict) -> BaseException:
    """Unpickle an error without calling its ``__init__`` (whose signature may differ)."""
    exc = cls.__new__(cls)
    exc.args = args
    exc.__dict__.update(state)
    return exc


class TTCAFError(Exception):
    """Base class of every error this library raises on purpose.

    Every subclass survives a pickle round trip (process pools and Dask send
    errors back from their workers) with its message and attributes.
    """

    def __reduce__(self):
        return _rebuild, (type(self), self.args, dict(self.__dict__))


class UnknownName(TTCAFError, KeyError):
    """A name (robot, frame, controller, estimator, contact model) is not known.

    Attributes:
        kind: What was looked up, e.g. ``"controller"``.
        name: The name given.
        valid: The names that would have worked.
    """

    def __init__(self, kind: str, name: str, valid: Iterable[str]):
        self.kind = kind
        self.name = name
        self.valid = list(dict.fromkeys(valid))  # each name once, in order
        super().__init__(f"unknown {kind} {name!r}{_did_you_mean(name, self.valid)}; "
                         f"valid: {_choices(self.valid)}")  # fmt: skip

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class RobotNotFound(UnknownName):
    """The robot is neither bundled, nor in example-robot-data, nor a file."""

    def __init__(self, name: str, valid: Iterable[str]):
        super().__init__("robot", name, valid)
        self.args = (
            f"unknown robot {name!r} (not a bundled robot, not an example-robot-data "
            f"robot, not an existing .urdf file){_did_you_mean(name, self.valid)}; "
            f"valid names: {_choices(self.valid)}",
        )


class FrameNotFound(UnknownName):
    """The contact frame is not a frame of the robot."""

    def __init__(self, name: str, valid: Iterable[str], robot: str = ""):
        super().__init__("frame", name, valid)
        where = f" of robot {robot!r}" if robot else ""
        self.args = (
            f"unknown frame {name!r}{where}{_did_you_mean(name, self.valid)}; "
            f"valid frames: {_choices(self.valid, 80)}",
        )


class URDFError(TTCAFError):
    """A URDF file is missing, unreadable or malformed."""


class ConfigurationError(TTCAFError, ValueError):
    """A parameter has a wrong type or value (negative stiffness, zero normal, ...)."""


class ScenarioError(ConfigurationError):
    """A scenario (or sweep) file is invalid; the message names the key and the file."""

    def __init__(self, message: str, key: str | None = None, file: str | None = None):
        self.key = key
        self.file = file
        where = []
        if key:
            where.append(f"key {key!r}")
        if file:
            where.append(f"in {file}")
        prefix = (" ".join(where) + ": ") if where else ""
        super().__init__(prefix + message)


class UnreachablePath(ConfigurationError):
    """The reference path leaves the workspace or the joint limits."""


class UnstableStep(ConfigurationError):
    """The plant step is too large for the contact stiffness to be integrated stably."""


class ResourceLimit(ConfigurationError):
    """A run (or sweep) would need more memory or variants than the limit allows."""


class GainRefused(ConfigurationError):
    """The sampled closed loop is unstable with a gain the scenario sets.

    Attributes:
        gain: The dotted key of the gain to lower (``"estimator.gain"``, ...), or
            of the setting at fault (``"environment.stiffness"``: a contact too stiff
            for the control rate, ``what = "setting"``).
    """

    def __init__(self, gain: str, message: str, what: str = "gain"):
        self.gain = gain
        super().__init__(f"{what} {gain} refused: {message}")


class SimulationDiverged(TTCAFError):
    """The closed loop produced a non-finite or runaway state.

    Attributes:
        time: Simulated time (s) at which divergence was detected.
        reason: What was detected.
    """

    def __init__(self, time: float, reason: str):
        self.time = float(time)
        self.reason = reason
        super().__init__(f"simulation diverged at t = {self.time:.4f} s: {reason}")


class InvalidSample(ConfigurationError):
    """A sample given to a controller is unusable (wrong size, not finite, off the period).

    The controller's state is left unchanged: the next valid sample continues.
    """


class ReferenceEnded(InvalidSample):
    """A sample's time lies outside the joint reference (before 0 or past its end).

    Nothing is clamped: the controller refuses the sample and its state is unchanged.
    """


class NotReady(TTCAFError, RuntimeError):
    """An object was used before it was prepared (``Controller.step`` before ``reset``)."""


class RunWarning(UserWarning):
    """What a finished run warns about (``metrics["warnings"]``), issued by
    :meth:`~ttcaf_pin.scenario.Scenario.run` through :mod:`warnings` when no
    ``on_warning`` callback takes them (the command line prints them itself)."""
