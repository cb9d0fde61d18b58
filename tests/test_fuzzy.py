"""Fuzzy system (SPEC section 4): against an independent Sugeno implementation, underflow, rules."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from ttcaf_pin.estimation import (
    PAPER_DELTA_LABELS,
    PAPER_FORCE_LABELS,
    PAPER_RATE_LABELS,
    PAPER_RULES,
    FuzzyInput,
    FuzzySystem,
    GaussianSet,
    RuleTable,
    label_values_evenly,
    paper_fuzzy_system,
)
from ttcaf_pin.exceptions import ConfigurationError, UnknownName

DELTA_MAX = 0.010  # m
V_MAX = 0.020  # m/s


@pytest.fixture
def paper():
    return paper_fuzzy_system(DELTA_MAX, V_MAX)


def _naive_zeta(system: FuzzySystem, x) -> np.ndarray:
    """Textbook formula: product of memberships over the grid, divided by their sum."""
    mus = [inp.memberships(xi) for inp, xi in zip(system.inputs, x)]
    w = np.array([math.prod(m) for m in itertools.product(*mus)])
    return w / w.sum()


# ------------------------------------------------------------ independent oracle
def test_output_matches_simpful_sugeno_product_weighted_average(paper):
    """Zero-order Sugeno, AND = product, weighted average, at 150 random inputs, to 1e-12.

    simpful is an independent implementation: it parses the 25 rules as text and
    evaluates its own Gaussian sets (standard-deviation convention, so
    ``sigma_simpful = sigma / sqrt(2)``).
    """
    simpful = pytest.importorskip("simpful")
    rng = np.random.default_rng(1)
    phi = rng.uniform(-1.0, 2.0, paper.n_rules)

    fs = simpful.FuzzySystem(operators=["AND_PRODUCT"], show_banner=False)
    for inp in paper.inputs:
        sets = [
            simpful.FuzzySet(
                function=simpful.Gaussian_MF(s.center, s.sigma / math.sqrt(2.0)), term=s.label
            )
            for s in inp.sets
        ]
        fs.add_linguistic_variable(inp.name, simpful.LinguisticVariable(sets, concept=inp.name))
    rules = []
    for L, (a, b) in enumerate(paper.rule_labels):
        fs.set_crisp_output_value(f"y{L}", float(phi[L]))
        rules.append(f"IF (delta IS {a}) AND (delta_dot IS {b}) THEN (force IS y{L})")
    fs.add_rules(rules)

    X = np.column_stack(
        [
            rng.uniform(-0.2 * DELTA_MAX, 1.2 * DELTA_MAX, 150),
            rng.uniform(-1.2 * V_MAX, 1.2 * V_MAX, 150),
        ]
    )
    ours = paper.basis_many(X) @ phi
    for (d, dd), y in zip(X, ours):
        fs.set_variable("delta", float(d))
        fs.set_variable("delta_dot", float(dd))
        ref = fs.Sugeno_inference(["force"])["force"]
        assert y == pytest.approx(ref, abs=1e-12)
        assert paper.output((d, dd), phi) == pytest.approx(ref, abs=1e-12)


def test_memberships_match_skfuzzy_gaussmf():
    """``exp(-((x-c)/s)^2)`` is skfuzzy's ``gaussmf`` with standard deviation ``s / sqrt(2)``."""
    skmem = pytest.importorskip("skfuzzy.membership")
    inp = FuzzyInput.evenly("delta", 0.0, DELTA_MAX, PAPER_DELTA_LABELS, 0.6)
    x = np.linspace(-0.005, 0.015, 301)
    for s in inp.sets:
        np.testing.assert_allclose(
            s.mu(x), skmem.gaussmf(x, s.center, s.sigma / math.sqrt(2)), rtol=1e-13
        )


def test_basis_is_textbook_value_when_nothing_underflows(paper):
    rng = np.random.default_rng(2)
    for _ in range(100):
        x = (rng.uniform(-0.5, 1.5) * DELTA_MAX, rng.uniform(-1.5, 1.5) * V_MAX)
        z = paper.basis(np.array(x))
        np.testing.assert_allclose(z, _naive_zeta(paper, x), rtol=1e-12, atol=1e-300)
        assert z.sum() == pytest.approx(1.0, abs=1e-14)


def test_basis_many_equals_basis_rows_and_out_buffer(paper):
    rng = np.random.default_rng(3)
    X = np.column_stack([rng.normal(0.005, 0.01, 40), rng.normal(0, 0.03, 40)])
    Z = paper.basis_many(X)
    assert Z.shape == (40, 25)
    out = np.empty(25)
    for x, z in zip(X, Z):
        np.testing.assert_allclose(z, paper.basis(x), rtol=0, atol=1e-15)
        assert paper.basis(x, out=out) is out
        np.testing.assert_allclose(out, z, rtol=0, atol=1e-15)


# ------------------------------------------------------------------- underflow
@pytest.mark.parametrize("sd, sv", [(1, 1), (-1, -1), (1, -1), (-1, 1)])
def test_basis_far_outside_is_finite_and_picks_nearest_rule(paper, sd, sv):
    """1e3 sigmas beyond the outer sets: every firing strength underflows (exp(-1e6)),
    yet zeta is finite, sums to 1 and is the one-hot vector of the nearest corner rule."""
    sig_d = paper.inputs[0].sigmas[0]
    sig_v = paper.inputs[1].sigmas[0]
    d = (DELTA_MAX if sd > 0 else 0.0) + sd * 1e3 * sig_d
    v = sv * (V_MAX + 1e3 * sig_v)
    assert np.all(paper.inputs[0].memberships(d) == 0.0)  # the naive formula would give 0/0
    for z in (paper.basis(np.array([d, v])), paper.basis_many([[d, v]])[0]):
        assert np.all(np.isfinite(z))
        assert z.sum() == pytest.approx(1.0, abs=1e-15)
        corner = paper.rule_index(
            delta=PAPER_DELTA_LABELS[-1 if sd > 0 else 0],
            delta_dot=PAPER_RATE_LABELS[-1 if sv > 0 else 0],
        )
        assert z[corner] == pytest.approx(1.0, abs=1e-15)


def test_basis_far_in_one_input_keeps_the_other_distribution(paper):
    """Far above VL in delta only: zeta is the VL row times the normalised rate memberships."""
    v = 0.3 * V_MAX
    z = paper.basis(np.array([DELTA_MAX + 1e3 * paper.inputs[0].sigmas[0], v])).reshape(5, 5)
    mv = paper.inputs[1].memberships(v)
    np.testing.assert_allclose(z[-1], mv / mv.sum(), rtol=1e-12)
    assert np.all(z[:-1] == 0.0)


# ------------------------------------------------------------------- the rules
def test_paper_rule_vl_ns_is_m():
    """The paper's example: "if delta is VL and delta_dot is NS then force is M"."""
    assert PAPER_RULES.consequent(delta="VL", delta_dot="NS") == "M"


def test_paper_table_structure():
    """Table 1 (SPEC 4) has the closed form label[(i + j) // 2] (rows delta_dot, columns delta)."""
    assert PAPER_RULES.row_input == "delta_dot" and PAPER_RULES.col_input == "delta"
    assert PAPER_RULES.row_labels == ("NM", "NS", "ZE", "PS", "PM")
    assert PAPER_RULES.col_labels == ("VS", "S", "M", "L", "VL")
    for i, row in enumerate(PAPER_RULES.row_labels):
        for j, col in enumerate(PAPER_RULES.col_labels):
            expect = PAPER_FORCE_LABELS[(i + j) // 2]
            assert PAPER_RULES.consequent(delta=col, delta_dot=row) == expect
    # The paper: in a linear environment only the ZE row matters.
    assert PAPER_RULES.cells[2] == ("S", "S", "M", "M", "L")


def test_consequents_from_table(paper):
    values = label_values_evenly(PAPER_FORCE_LABELS, 0.0, 0.8)
    assert values == pytest.approx({"VS": 0.0, "S": 0.2, "M": 0.4, "L": 0.6, "VL": 0.8}, abs=1e-15)
    phi = paper.consequents_from_table(PAPER_RULES, values)
    assert phi.shape == (25,)
    assert phi[paper.rule_index(delta="VL", delta_dot="NS")] == values["M"]
    assert phi[paper.rule_index(delta="VS", delta_dot="NM")] == 0.0
    assert phi[paper.rule_index(delta="VL", delta_dot="PM")] == 0.8
    # rule order: delta major, delta_dot minor
    assert paper.rule_labels[paper.rule_index(delta="S", delta_dot="PS")] == ("S", "PS")
    assert paper.rule_index(delta="S", delta_dot="PS") == 1 * 5 + 3
    # A mapping table in input order gives the same.
    mapping = PAPER_RULES.as_rules(paper.input_names)
    np.testing.assert_array_equal(paper.consequents_from_table(mapping, values), phi)
    with pytest.raises(UnknownName, match="VL"):
        paper.consequents_from_table(PAPER_RULES, {"VS": 0, "S": 1, "M": 2, "L": 3})
    with pytest.raises(ConfigurationError, match="no rule"):
        paper.consequents_from_table({("VS", "NM"): "VS"}, values)


def test_user_rule_table_errors():
    with pytest.raises(ConfigurationError, match="2 rows of 2"):
        RuleTable("a", ("x", "y"), "b", ("p", "q"), (("x", "y"),))
    t = RuleTable("a", ("x", "y"), "b", ("p", "q"), (("lo", "lo"), ("lo", "hi")))
    assert t.consequent(a="y", b="q") == "hi"
    with pytest.raises(UnknownName, match="valid: x, y"):
        t.consequent(a="z", b="q")
    with pytest.raises(ConfigurationError):
        t.consequent(a="x")


# -------------------------------------------------------------------- layout
def test_paper_layout_evenly():
    """delta_max 10 mm, v_max 20 mm/s: centres 0..10 mm (sigma 1.5 mm), -20..20 mm/s (7 mm/s)."""
    s = paper_fuzzy_system(0.010, 0.020)
    assert s.input_names == ("delta", "delta_dot")
    assert s.n_rules == 25
    np.testing.assert_allclose(s.inputs[0].centers, [0, 0.0025, 0.005, 0.0075, 0.010], atol=1e-15)
    np.testing.assert_allclose(s.inputs[0].sigmas, 0.0015, rtol=1e-12)
    np.testing.assert_allclose(s.inputs[1].centers, [-0.02, -0.01, 0, 0.01, 0.02], atol=1e-15)
    np.testing.assert_allclose(s.inputs[1].sigmas, 0.007, rtol=1e-12)
    assert s.inputs[0].labels == PAPER_DELTA_LABELS and s.inputs[1].labels == PAPER_RATE_LABELS


def test_three_inputs_ragged_grid():
    """More than two inputs with different set counts: still the textbook value."""
    s = FuzzySystem(
        [
            FuzzyInput.evenly("a", 0, 1, ["x", "y"], 0.5),
            FuzzyInput.evenly("b", 0, 1, ["p", "q", "r"], 0.5),
            FuzzyInput.evenly("c", -1, 1, ["u", "v", "w", "t"], 0.8),
        ]
    )
    assert s.n_rules == 24
    rng = np.random.default_rng(4)
    X = rng.uniform(-0.5, 1.5, (30, 3))
    Z = s.basis_many(X)
    for x, z in zip(X, Z):
        np.testing.assert_allclose(s.basis(x), _naive_zeta(s, x), rtol=1e-12)
        np.testing.assert_allclose(z, _naive_zeta(s, x), rtol=1e-12)
    assert s.rule_labels[s.rule_index(a="y", b="p", c="w")] == ("y", "p", "w")


def test_validation_errors():
    with pytest.raises(ConfigurationError, match="sigma must be finite and > 0"):
        GaussianSet("VS", 0.0, 0.0)
    with pytest.raises(ConfigurationError, match="finite"):
        GaussianSet("VS", float("nan"), 1.0)
    with pytest.raises(ConfigurationError, match="duplicate labels"):
        FuzzyInput("d", [GaussianSet("A", 0, 1), GaussianSet("A", 1, 1)])
    with pytest.raises(ConfigurationError, match="lo < hi"):
        FuzzyInput.evenly("d", 1.0, 1.0, ["A", "B"], 0.5)
    with pytest.raises(ConfigurationError, match="width_ratio"):
        FuzzyInput.evenly("d", 0.0, 1.0, ["A", "B"], 0.0)
    with pytest.raises(ConfigurationError, match="delta_max"):
        paper_fuzzy_system(0.0, 1.0)
    with pytest.raises(ConfigurationError, match=r"\(k, 2\)"):
        paper_fuzzy_system(1.0, 1.0).basis_many(np.zeros((3, 3)))
    with pytest.raises(ConfigurationError, match="25 rows"):
        paper_fuzzy_system(1.0, 1.0).output((0.1, 0.1), np.zeros(24))
    with pytest.raises(UnknownName, match="VS, S, M, L, VL"):
        paper_fuzzy_system(1.0, 1.0).rule_index(delta="XL", delta_dot="ZE")
