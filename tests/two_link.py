"""Closed form of the paper's 2-link arm (SPEC section 2), world x-z placement:
the oracle several test files check the library against (l = m = 1, g = 9.8)."""

from __future__ import annotations

import math

import numpy as np

G = 9.8


def M_cf(q):
    c2 = math.cos(q[1])
    return np.array([[3.0 + 2.0 * c2, 1.0 + c2], [1.0 + c2, 1.0]])


def h_cf(q, v):
    q1, q2 = q
    d1, d2 = v
    s2, c1, c12 = math.sin(q2), math.cos(q1), math.cos(q1 + q2)
    return np.array([-s2 * (2 * d1 * d2 + d2 * d2) + 2 * G * c1 + G * c12, s2 * d1 * d1 + G * c12])


def Mdot_cf(q, v):
    s2 = math.sin(q[1])
    d2 = v[1]
    return np.array([[-2 * s2 * d2, -s2 * d2], [-s2 * d2, 0.0]])


def J_cf(q):
    """Linear contact Jacobian in world axes (3 x 2): paper (x, y) = world (x, z)."""
    q1, q2 = q
    s1, c1, s12, c12 = math.sin(q1), math.cos(q1), math.sin(q1 + q2), math.cos(q1 + q2)
    return np.array([[-s1 - s12, -s12], [0.0, 0.0], [c1 + c12, c12]])


def p_cf(q):
    q1, q2 = q
    return np.array([math.cos(q1) + math.cos(q1 + q2), 0.0, math.sin(q1) + math.sin(q1 + q2)])
