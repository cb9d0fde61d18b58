"""One registry implementation for every pluggable family.

Controllers (:data:`~ttcaf_pin.controllers.CONTROLLERS`), contact models
(:data:`~ttcaf_pin.contact.CONTACT_MODELS`) and force estimators
(:data:`~ttcaf_pin.estimators.ESTIMATORS`) are each a :class:`Registry`: a
mapping from a name to a class, which

* accepts only concrete subclasses of the family's base class that carry a
  non-empty ``name`` class attribute;
* refuses to silently replace a name taken by another class (pass
  ``replace=True`` to mean it; re-registering the *same* class, e.g. after a
  module reload, is allowed);
* resolves an import path ``"package.module:Class"`` as well as a registered
  name, so a scenario file can name a class that lives in the user's own
  package (every worker process of a sweep can import it);
* builds instances with parameters checked against the class signature
  (unknown and missing parameters are errors that list the valid ones).

Sweeps ship the user registrations that a worker process cannot import (a
class defined in ``__main__``, a notebook or a ``python -c`` session) with each
task: :func:`plugin_payload` serialises them by value (with ``cloudpickle``)
and :func:`install_plugins` registers them in the worker.
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import os
import pickle
from collections.abc import Iterable, Iterator, MutableMapping
from typing import Any, Generic, TypeVar

from .exceptions import ConfigurationError, UnknownName

__all__ = [
    "Registry",
    "init_params",
    "import_class",
    "extend_import_path",
    "user_classes",
    "plugin_payload",
    "install_plugins",
]

T = TypeVar("T")


def init_params(cls: type) -> list[str]:
    """Names of the keyword-able constructor parameters of ``cls``.

    When ``__init__`` takes ``**kwargs``, the parameters of the base classes'
    constructors are included (a subclass that forwards its extra keywords to
    its base accepts those too).
    """
    names: list[str] = []
    for klass in cls.__mro__:
        if "__init__" not in vars(klass) or klass is object:
            continue
        sig = inspect.signature(klass.__init__)
        params = list(sig.parameters.values())[1:]
        for p in params:
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name not in names:
                names.append(p.name)
        if not any(p.kind is p.VAR_KEYWORD for p in params):
            break
    return names


def _required_params(cls: type) -> list[str]:
    sig = inspect.signature(cls.__init__)
    return [
        p.name
        for p in list(sig.parameters.values())[1:]
        if p.default is p.empty and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
    ]


def extend_import_path(dirs) -> None:
    """Append each of ``dirs`` to ``sys.path`` that is not on it yet (for good: the classes
    imported from there are imported again by name in sweep workers, which inherit the
    parent's path)."""
    import sys

    for d in dirs:
        d = os.path.abspath(str(d))
        if d not in (os.path.abspath(p or os.curdir) for p in sys.path):
            sys.path.append(d)


def import_class(path: str, kind: str = "class") -> type:
    """Import ``"package.module:Class"`` (or ``"package.module:Outer.Inner"``).

    Raises:
        UnknownName: The module cannot be imported or has no such attribute.
    """
    module, _, attr = path.partition(":")
    if not module or not attr:
        raise UnknownName(kind, path, ["an import path 'package.module:Class'"])
    try:
        obj: Any = importlib.import_module(module)
    except ImportError as exc:
        raise UnknownName(kind, path, [f"(cannot import module {module!r}: {exc})"]) from None
    try:
        for part in attr.split("."):
            obj = getattr(obj, part)
    except AttributeError:
        raise UnknownName(kind, path, [f"(module {module!r} has no {attr!r})"]) from None
    if not isinstance(obj, type):
        raise ConfigurationError(f"{kind} {path!r} is not a class: {obj!r}")
    return obj


class Registry(MutableMapping[str, type[T]], Generic[T]):
    """Name -> class, for one family of pluggable classes.

    Args:
        kind: What the family is called in messages (``"controller"``).
        base: The family's base class; registered classes must subclass it.

    ``registry[name]`` also accepts an import path ``"pkg.mod:Class"``
    (imported and checked, not added). ``registry[name] = cls`` is
    :meth:`register` without ``replace``.
    """

    def __init__(self, kind: str, base: type):
        self.kind = kind
        self.base = base
        self._classes: dict[str, type[T]] = {}

    # ------------------------------------------------------------- mapping
    def __getitem__(self, name: str) -> type[T]:
        cls = self._classes.get(name)
        if cls is not None:
            return cls
        if isinstance(name, str) and ":" in name:
            cls = import_class(name, self.kind)
            self.check(cls, require_name=False)
            return cls
        raise UnknownName(self.kind, name, list(self._classes))

    def __setitem__(self, name: str, cls: type[T]) -> None:
        if getattr(cls, "name", None) != name:
            raise ConfigurationError(
                f"{self.kind} {name!r}: the class's 'name' attribute must be {name!r}, "
                f"got {getattr(cls, 'name', None)!r}"
            )
        self.register(cls)

    def __delitem__(self, name: str) -> None:
        del self._classes[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._classes)

    def __len__(self) -> int:
        return len(self._classes)

    def __contains__(self, name: object) -> bool:
        return name in self._classes

    def __repr__(self) -> str:
        return f"Registry({self.kind!r}, {list(self._classes)})"

    # ------------------------------------------------------------- checks
    def check(self, cls: object, *, require_name: bool = True) -> type[T]:
        """Raise :class:`ConfigurationError` unless ``cls`` is a concrete member class."""
        if not (isinstance(cls, type) and issubclass(cls, self.base)):
            raise ConfigurationError(
                f"can only register a {self.base.__name__} subclass as a {self.kind}, got {cls!r}"
            )
        if inspect.isabstract(cls):
            missing = ", ".join(sorted(cls.__abstractmethods__))
            raise ConfigurationError(
                f"{cls.__name__} cannot be used as a {self.kind}: abstract method(s) {missing}"
            )
        name = getattr(cls, "name", "")
        if require_name and (not isinstance(name, str) or not name):
            raise ConfigurationError(
                f"{cls.__name__} needs a non-empty class attribute 'name' to be registered"
            )
        return cls

    # ------------------------------------------------------------- use
    def register(self, cls: type[T] | None = None, *, replace: bool = False) -> Any:
        """Add ``cls`` under ``cls.name``; usable as ``@register`` or ``@register(replace=True)``.

        Raises:
            ConfigurationError: Not a concrete subclass of the base class, no
                ``name``, or the name is taken by another class and ``replace``
                is False.
        """
        if cls is None:
            return lambda c: self.register(c, replace=replace)
        self.check(cls)
        name = cls.name  # type: ignore[attr-defined]
        old = self._classes.get(name)
        same = old is not None and (
            old is cls or (old.__module__, old.__qualname__) == (cls.__module__, cls.__qualname__)
        )
        if old is not None and not same and not replace:
            raise ConfigurationError(
                f"{self.kind} name {name!r} is already registered by "
                f"{old.__module__}.{old.__qualname__}; pass replace=True to replace it"
            )
        self._classes[name] = cls
        return cls

    def names(self) -> list[str]:
        """Registered names, in registration order."""
        return list(self._classes)

    def resolve(self, name: str) -> type[T]:
        """The class for a registered name or an import path ``"pkg.mod:Class"``."""
        return self[name]

    def check_params(self, name: str, params: Iterable[str], skip: int = 0) -> type[T]:
        """Check parameter names against the class signature; returns the class.

        ``skip`` leading positional parameters are given by the caller (not
        checked, not required).
        """
        cls = self[name]
        valid = init_params(cls)
        for key in params:
            if key not in valid[skip:]:
                raise ConfigurationError(
                    f"unknown parameter {key!r} for {self.kind} {name!r}; valid parameters: "
                    f"{', '.join(valid[skip:]) if valid[skip:] else '(none)'}"
                )
        return cls

    def build(self, name: str, *args: Any, **params: Any) -> T:
        """``cls(*args, **params)`` with errors that list the valid names and parameters."""
        cls = self.check_params(name, params, skip=len(args))
        missing = [r for r in _required_params(cls)[len(args) :] if r not in params]
        if missing:
            raise ConfigurationError(
                f"{self.kind} {name!r} needs parameter(s) {', '.join(missing)}; valid "
                f"parameters: {', '.join(init_params(cls)[len(args) :])}"
            )
        return cls(*args, **params)


# ------------------------------------------------------------- plug-ins
_BUILTIN_PREFIX = __name__.rpartition(".")[0] + "."


def user_classes(wanted: Iterable[tuple[Registry, Iterable[str]]]) -> list[tuple[str, type]]:
    """``(kind, class)`` of the named classes that are defined outside this package.

    Args:
        wanted: ``(registry, names)`` pairs; unknown names and import paths
            (``"pkg.mod:Class"``, which a worker imports itself) are skipped.
    """
    out: list[tuple[str, type]] = []
    for reg, names in wanted:
        for name in names:
            cls = reg._classes.get(name)
            if cls is None or (reg.kind, cls) in out:
                continue
            if not (cls.__module__ + ".").startswith(_BUILTIN_PREFIX):
                out.append((reg.kind, cls))
    return out


def plugin_payload(wanted: Iterable[tuple[Registry, Iterable[str]]]) -> bytes | None:
    """Serialise user registrations for worker processes; None when there are none.

    Classes defined in ``__main__`` (a script, a notebook, ``python -c``) are
    pickled by value with ``cloudpickle``; classes of importable modules by
    reference (the worker imports them).

    Args:
        wanted: ``(registry, names)`` pairs: the names the tasks use.

    Raises:
        ConfigurationError: A ``__main__`` class and no ``cloudpickle``, or a
            class that cannot be serialised; the message says what to do.
    """
    classes = user_classes(wanted)
    if not classes:
        return None
    by_value = [c for _, c in classes if c.__module__ == "__main__"]
    try:
        import cloudpickle
    except ImportError:
        if by_value:
            raise ConfigurationError(
                f"{by_value[0].__name__} is defined in __main__ and cannot reach the worker "
                "processes: install cloudpickle, or move the class to an importable module "
                "and name it as 'package.module:Class' in the scenario"
            ) from None
        dumps = pickle.dumps
    else:
        dumps = cloudpickle.dumps
    try:
        return dumps(classes)
    except Exception as exc:  # noqa: BLE001 - any pickling failure
        raise ConfigurationError(
            f"cannot send the user registrations to the worker processes ({exc}); move the "
            "classes to an importable module and name them as 'package.module:Class'"
        ) from None


_INSTALLED: set[str] = set()


def install_plugins(payload: bytes | None, registries: dict[str, Registry]) -> None:
    """Register the classes of :func:`plugin_payload` (in a worker; once per payload)."""
    if not payload:
        return
    digest = hashlib.sha1(payload).hexdigest()
    if digest in _INSTALLED:
        return
    for kind, cls in pickle.loads(payload):
        reg = registries[kind]
        if reg._classes.get(cls.name) is not cls:
            reg.register(cls, replace=True)
    _INSTALLED.add(digest)
