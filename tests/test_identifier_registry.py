"""Contact identifiers are a registry like the estimators': a user subclass registered by
name, resolved by name or by import path ``"module:Class"``, errors that list the choices."""

from __future__ import annotations

import sys
import textwrap

import pytest

from ttcaf_pin.contact import Spring
from ttcaf_pin.estimation import (
    IDENTIFIERS,
    ContactIdentifier,
    NoIdentifier,
    available_identifiers,
    make_identifier,
    register_identifier,
    resolve_identifier,
)
from ttcaf_pin.exceptions import ConfigurationError, UnknownName
from ttcaf_pin.registry import Registry

BUILT_IN = ["none", "linear", "hunt-crossley", "auto", "track"]


class ShiftedBelief(ContactIdentifier):
    """The believed law moved by a fixed offset (m): a minimal user identifier."""

    name = "test-shifted"

    def __init__(self, offset: float = 0.0, **kw):
        super().__init__(**kw)
        self.offset = float(offset)

    def reset(self, robot, plane, belief, dt, hints) -> None:
        self.belief = belief

    def update(self, t, terms, v, tau_prev, f_hat, f_measured) -> None:
        return None

    def force(self, d, v=0.0):
        return self.belief.normal_force(d - self.offset, v)

    def slope(self, d):
        return self.belief.stiffness(d - self.offset)


@pytest.fixture
def shifted():
    register_identifier(ShiftedBelief)
    yield ShiftedBelief
    IDENTIFIERS.pop("test-shifted", None)


@pytest.fixture
def plugin_module(tmp_path, monkeypatch):
    """A user identifier in an importable module of its own (what a scenario file names)."""
    (tmp_path / "user_identifier_plugin.py").write_text(
        textwrap.dedent(
            """
            from ttcaf_pin.estimation import NoIdentifier

            class Quiet(NoIdentifier):
                name = "test-quiet"

                def __init__(self, level: float = 1.0, **kw):
                    super().__init__(**kw)
                    self.level = level

            class NotAnIdentifier:
                name = "test-not"
            """
        )
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    yield "user_identifier_plugin"
    sys.modules.pop("user_identifier_plugin", None)


def test_identifiers_are_a_registry_with_the_built_ins_in_order():
    assert isinstance(IDENTIFIERS, Registry)
    assert IDENTIFIERS.kind == "identifier" and IDENTIFIERS.base is ContactIdentifier
    assert available_identifiers()[: len(BUILT_IN)] == BUILT_IN
    for name in BUILT_IN:
        assert resolve_identifier(name) is IDENTIFIERS[name]
        assert resolve_identifier(name).name == name


def test_user_identifier_registered_and_resolved_by_name(shifted):
    assert "test-shifted" in available_identifiers()
    assert resolve_identifier("test-shifted") is shifted
    ident = make_identifier("test-shifted", offset=0.002, k_i=5.0)
    assert isinstance(ident, shifted) and ident.offset == 0.002 and ident.k_i == 5.0
    belief = Spring(stiffness=1000.0)
    ident.reset(None, None, belief, 1e-3, None)
    assert ident.force(0.005) == pytest.approx(belief.normal_force(0.003, 0.0))
    # the inverse of the base class works on the user's law
    assert ident.inverse(3.0) == pytest.approx(0.005)


def test_user_identifier_resolved_by_import_path(shifted, plugin_module):
    # a class registered under a name is also reachable by its import path
    assert resolve_identifier(f"{__name__}:ShiftedBelief") is shifted
    # a class never registered: the import path is the only way to name it
    cls = resolve_identifier(f"{plugin_module}:Quiet")
    assert cls.__name__ == "Quiet" and issubclass(cls, NoIdentifier)
    assert "test-quiet" not in IDENTIFIERS  # looked up, not added
    ident = make_identifier(f"{plugin_module}:Quiet", level=2.0)
    assert type(ident) is cls and ident.level == 2.0 and not ident.active


def test_lookup_errors_name_the_valid_choices(plugin_module):
    with pytest.raises(UnknownName) as ei:
        resolve_identifier("hunt-crosley")
    assert ei.value.kind == "identifier"
    assert ei.value.valid[: len(BUILT_IN)] == BUILT_IN
    assert "hunt-crossley" in str(ei.value) and "valid:" in str(ei.value)
    with pytest.raises(UnknownName, match="cannot import module"):
        resolve_identifier("no_such_module_xyz:Identifier")
    with pytest.raises(UnknownName, match="has no"):
        resolve_identifier(f"{plugin_module}:Missing")
    with pytest.raises(ConfigurationError, match="ContactIdentifier subclass"):
        resolve_identifier(f"{plugin_module}:NotAnIdentifier")
    with pytest.raises(ConfigurationError, match="unknown parameter 'levle'.*level"):
        make_identifier(f"{plugin_module}:Quiet", levle=2.0)


def test_registration_is_checked_like_the_estimators(shifted):
    impostor = type("Impostor", (ShiftedBelief,), {"name": "linear"})
    with pytest.raises(ConfigurationError, match="already registered.*replace=True"):
        register_identifier(impostor)
    assert IDENTIFIERS["linear"] is not impostor
    with pytest.raises(ConfigurationError, match="subclass"):
        register_identifier(type("NotOne", (), {"name": "x"}))
    with pytest.raises(ConfigurationError, match="abstract"):
        register_identifier(type("Abstract", (ContactIdentifier,), {"name": "test-abstract"}))
    # the decorator form, with replace=True on purpose
    again = register_identifier(replace=True)(type("Again", (ShiftedBelief,), {}))
    assert IDENTIFIERS["test-shifted"] is again


def test_old_import_path_is_the_same_registry():
    from ttcaf_pin import identification, tracking

    assert identification.IDENTIFIERS is IDENTIFIERS
    assert identification.register_identifier is register_identifier
    assert identification.resolve_identifier is resolve_identifier
    assert tracking.SurfaceTracker is IDENTIFIERS["track"]
