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


def test_top_level_register_identifier_is_the_registry():
    import ttcaf_pin as tp

    assert tp.register_identifier is register_identifier and tp.IDENTIFIERS is IDENTIFIERS
    assert "register_identifier" in tp.__all__


def _identified_scenario(tmp_path, model: str, extra: str = "") -> str:
    from pathlib import Path

    text = (
        Path(__file__).resolve().parents[1] / "examples/identification/paper_k_x2.toml"
    ).read_text()
    text = text.replace('model = "auto"', f'model = "{model}"{extra}').replace(
        "duration = 20.0", "duration = 0.2"
    )
    text = text.replace("window = [10.0, 20.0]", "window = [0.1, 0.2]")
    path = tmp_path / "ident.toml"
    path.write_text(text)
    return str(path)


def test_scenario_file_names_an_identifier_by_import_path(tmp_path, monkeypatch):
    """A plug-in identifier next to the scenario file, named by import path in
    ``[identification] model``: the run uses it (no PYTHONPATH needed)."""
    from ttcaf_pin.scenario import load_scenario

    (tmp_path / "ident_plugin_beside.py").write_text(
        textwrap.dedent(
            """
            from ttcaf_pin.estimation.identification import AutoIdentifier

            class Beside(AutoIdentifier):
                name = "test-beside"

                def __init__(self, margin: float = 0.0, **kw):
                    super().__init__(**kw)
                    self.margin = margin
            """
        )
    )
    monkeypatch.chdir("/")
    sc = load_scenario(
        _identified_scenario(tmp_path, "ident_plugin_beside:Beside", "\nmargin = 0.5")
    )
    try:
        r = sc.run()
        assert r.metrics["identification"]["model"] == "test-beside"
    finally:
        sys.modules.pop("ident_plugin_beside", None)
        IDENTIFIERS.pop("test-beside", None)


def test_scenario_unknown_identifier_names_key_and_choices(tmp_path):
    from ttcaf_pin.exceptions import ScenarioError
    from ttcaf_pin.scenario import load_scenario

    with pytest.raises(ScenarioError) as err:
        load_scenario(_identified_scenario(tmp_path, "lineer"))
    msg = str(err.value)
    assert "identification.model" in msg and "did you mean 'linear'" in msg and "track" in msg
