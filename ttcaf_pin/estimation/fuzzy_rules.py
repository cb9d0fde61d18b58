"""Linguistic rule bases of the fuzzy estimator: the paper's labels and its Table 1.

A :class:`RuleTable` maps each pair of input labels of a two-input system to an
output label; :func:`label_values_evenly` gives the output labels values (N for
the force estimator) to start its consequents from (docs/theory.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..exceptions import ConfigurationError, UnknownName

__all__ = [
    "RuleTable",
    "PAPER_RULES",
    "PAPER_DELTA_LABELS",
    "PAPER_RATE_LABELS",
    "PAPER_FORCE_LABELS",
    "label_values_evenly",
]

#: The paper's sets of the penetration input (Very Small ... Very Large).
PAPER_DELTA_LABELS: tuple[str, ...] = ("VS", "S", "M", "L", "VL")
#: The paper's sets of the penetration-rate input (Negative Medium ... Positive Medium).
PAPER_RATE_LABELS: tuple[str, ...] = ("NM", "NS", "ZE", "PS", "PM")
#: The paper's output labels (force Very Small ... Very Large).
PAPER_FORCE_LABELS: tuple[str, ...] = ("VS", "S", "M", "L", "VL")


@dataclass(frozen=True)
class RuleTable:
    """A two-input rule base printed as a table (like the paper's Table 1).

    ``cells[i][j]`` is the consequent label of the rule
    "IF ``row_input`` is ``row_labels[i]`` AND ``col_input`` is ``col_labels[j]``".

    Args:
        row_input: Name of the input along the rows.
        row_labels: Its labels, top to bottom.
        col_input: Name of the input along the columns.
        col_labels: Its labels, left to right.
        cells: One row of consequent labels per row label.
    """

    row_input: str
    row_labels: tuple[str, ...]
    col_input: str
    col_labels: tuple[str, ...]
    cells: tuple[tuple[str, ...], ...]

    def __post_init__(self):
        object.__setattr__(self, "row_labels", tuple(self.row_labels))
        object.__setattr__(self, "col_labels", tuple(self.col_labels))
        object.__setattr__(self, "cells", tuple(tuple(r) for r in self.cells))
        if self.row_input == self.col_input:
            raise ConfigurationError(
                f"RuleTable: row and column inputs are both {self.row_input!r}"
            )
        if len(self.cells) != len(self.row_labels) or any(
            len(r) != len(self.col_labels) for r in self.cells
        ):
            raise ConfigurationError(
                f"RuleTable: cells must be {len(self.row_labels)} rows of {len(self.col_labels)} "
                f"labels, got shape {[len(r) for r in self.cells]}"
            )

    @property
    def inputs(self) -> tuple[str, str]:
        """``(row_input, col_input)``."""
        return (self.row_input, self.col_input)

    def consequent(self, **labels: str) -> str:
        """The output label for one antecedent.

        Example: ``PAPER_RULES.consequent(delta="VL", delta_dot="NS") == "M"``.

        Raises:
            ConfigurationError: Not exactly the table's two inputs given.
            UnknownName: A label the table does not have.
        """
        if set(labels) != {self.row_input, self.col_input}:
            raise ConfigurationError(
                f"RuleTable.consequent needs exactly {self.row_input}=... and "
                f"{self.col_input}=..., got {sorted(labels)}"
            )
        r, c = labels[self.row_input], labels[self.col_input]
        if r not in self.row_labels:
            raise UnknownName(f"label of input {self.row_input!r}", r, self.row_labels)
        if c not in self.col_labels:
            raise UnknownName(f"label of input {self.col_input!r}", c, self.col_labels)
        return self.cells[self.row_labels.index(r)][self.col_labels.index(c)]

    def as_rules(self, order: Sequence[str]) -> dict[tuple[str, ...], str]:
        """``{antecedent labels in input ``order``: consequent label}``."""
        order = tuple(order)
        if set(order) != {self.row_input, self.col_input} or len(order) != 2:
            raise ConfigurationError(
                f"RuleTable over inputs {self.inputs} cannot be used for inputs {order}"
            )
        out = {}
        for i, r in enumerate(self.row_labels):
            for j, c in enumerate(self.col_labels):
                by_name = {self.row_input: r, self.col_input: c}
                out[tuple(by_name[n] for n in order)] = self.cells[i][j]
        return out

    def __str__(self) -> str:
        head = f"{self.row_input} \\ {self.col_input}"
        w = max(len(head), *(len(x) for x in self.row_labels))
        lines = [head.ljust(w) + "  " + "  ".join(c.ljust(3) for c in self.col_labels)]
        for r, row in zip(self.row_labels, self.cells):
            lines.append(r.ljust(w) + "  " + "  ".join(c.ljust(3) for c in row))
        return "\n".join(lines)


#: The paper's Table 1: rows ``delta_dot`` NM..PM, columns ``delta`` VS..VL (docs/theory.md).
PAPER_RULES = RuleTable(
    row_input="delta_dot",
    row_labels=PAPER_RATE_LABELS,
    col_input="delta",
    col_labels=PAPER_DELTA_LABELS,
    cells=(
        ("VS", "VS", "S", "S", "M"),  # NM
        ("VS", "S", "S", "M", "M"),  # NS
        ("S", "S", "M", "M", "L"),  # ZE
        ("S", "M", "M", "L", "L"),  # PS
        ("M", "M", "L", "L", "VL"),  # PM
    ),
)


def label_values_evenly(labels: Sequence[str], lo: float, hi: float) -> dict[str, float]:
    """Map output labels to values evenly spaced over ``[lo, hi]`` (first label -> ``lo``).

    ``label_values_evenly(PAPER_FORCE_LABELS, 0, f_max)`` is the documented map (docs/theory.md)
    ``VS = 0, S, M, L, VL = f_max``.
    """
    labels = tuple(labels)
    if len(labels) == 1:
        return {labels[0]: float(lo)}
    vals = np.linspace(float(lo), float(hi), len(labels))
    return {lb: float(v) for lb, v in zip(labels, vals)}
