"""Helpers of the animation and plotting tests.

- :func:`synthetic_result`: a stand-in for the simulator's result (duck-typed,
  a ``types.SimpleNamespace``): the bundled planar-2link arm following the
  paper's wall path (inverse kinematics in closed form), a made-up force
  response and estimate. No simulation is run.
- :func:`html_commands`: decode the Meshcat commands embedded in a static HTML
  (base64 msgpack in ``fetch("data:...")`` calls).
- :func:`network_urls`: the http(s) URLs of an HTML text that are not XML
  namespace names (what a page could load from the network).
"""

from __future__ import annotations

import base64
import re
import types

import numpy as np

from ttcaf_pin.robot import load_robot

WALL_X = 1.2


class _Plane:
    """Duck-typed contact plane (``point``, ``normal``), the paper's wall."""

    def __init__(self, point, normal):
        self.point = np.asarray(point, dtype=float)
        self.normal = np.asarray(normal, dtype=float)


def make_plane(point, normal):
    try:
        from ttcaf_pin.contact import Plane

        return Plane(point, normal)
    except ImportError:  # written in parallel; duck typing is enough here
        return _Plane(point, normal)


def ik_2link(x: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Joint angles (N, 2) of the bundled arm (l1 = l2 = 1, elbow q2 > 0) reaching (x, z)."""
    c2 = np.clip((x**2 + z**2 - 2.0) / 2.0, -1.0, 1.0)
    q2 = np.arccos(c2)
    q1 = np.arctan2(z, x) - np.arctan2(np.sin(q2), 1.0 + np.cos(q2))
    return np.column_stack([q1, q2])


def synthetic_result(duration: float = 20.0, rate: float = 1000.0, name: str = "paper"):
    """A planar-2link run along the paper's wall path, without simulating anything."""
    robot = load_robot("planar-2link")
    t = np.arange(int(round(duration * rate)) + 1) / rate
    kf = 86.9
    f_d_n = 0.3 + 0.2 * np.sin(2 * np.pi * t)
    # Force response: a little lag and a decaying start-up error.
    f_n = f_d_n * (1.0 + 0.01 * np.sin(2 * np.pi * t - 0.4)) + 0.05 * np.exp(-t)
    f_hat_n = f_n + 0.004 * np.sin(7 * t)
    z_ref = 0.5 * np.cos(np.pi * t / 10.0) + 0.5
    x_ref = WALL_X + f_d_n / kf
    x_act = WALL_X + f_n / kf
    z_act = z_ref + 0.002 * np.exp(-t) * np.cos(3 * t)
    q_d = ik_2link(x_ref, z_ref)
    q = ik_2link(x_act, z_act)
    v = np.gradient(q, t, axis=0)
    v_d = np.gradient(q_d, t, axis=0)
    e = q_d - q
    edot = v_d - v
    zeros = np.zeros_like(t)
    ex = np.array([1.0, 0.0, 0.0])  # n = -x: a force along +x presses on the wall
    f = f_n[:, None] * ex
    f_hat = f_hat_n[:, None] * ex
    f_d = f_d_n[:, None] * ex
    p = np.column_stack([x_act, zeros, z_act])
    p_ref = np.column_stack([x_ref, zeros, z_ref])
    tau = np.column_stack([20 * np.cos(q[:, 0]) + 2 * np.sin(3 * t), 9.8 * np.cos(q.sum(1))])
    window = (duration / 2, duration)
    sel = t >= window[0]
    e_f = f_d_n - f_n
    metrics = {
        "controller": "ttcaf",
        "estimator": "fuzzy",
        "force_error_peak_pct": float(100 * np.max(np.abs(e_f[sel])) / np.max(f_d_n[sel])),
        "force_error_rms_pct": float(
            100 * np.sqrt(np.mean(e_f[sel] ** 2)) / np.sqrt(np.mean(f_d_n[sel] ** 2))
        ),
        "force_estimate_rms_error": float(np.sqrt(np.mean((f_hat_n - f_n)[sel] ** 2))),
        "position_error_peak": float(np.max(np.linalg.norm(p_ref - p, axis=1)[sel])),
        "window": list(window),
        "duration": duration,
        "control_rate": rate,
    }
    return types.SimpleNamespace(
        name=name,
        robot=robot,
        plane=make_plane([WALL_X, 0.0, 0.0], [-1.0, 0.0, 0.0]),
        controller="ttcaf",
        estimator="fuzzy",
        t=t,
        q=q.copy(),
        q_angles=q.copy(),
        v=v,
        tau=tau,
        q_d_angles=q_d,
        v_d=v_d,
        e=e,
        edot=edot,
        p=p,
        p_ref=p_ref,
        f=f,
        f_hat=f_hat,
        f_d=f_d,
        f_n=f_n,
        f_hat_n=f_hat_n,
        f_d_n=f_d_n,
        metrics=metrics,
        window=window,
    )


_FETCH = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')


def html_commands(html: str) -> list[dict]:
    """The Meshcat commands of a static HTML, decoded, in page order."""
    import umsgpack

    return [umsgpack.unpackb(base64.b64decode(m)) for m in _FETCH.findall(html)]


# XML namespace names are identifiers, never fetched.
_NAMESPACES = (
    "http://www.w3.org/",
    "http://www.collada.org/2005/11/COLLADASchema",
)


def network_urls(html: str) -> list[str]:
    """http(s) URLs in ``html`` other than XML namespace names."""
    urls = re.findall(r"https?://[^\s\"'<>)\\]+", html)
    return sorted({u for u in urls if not u.startswith(_NAMESPACES)})


def resource_loads(html: str) -> list[str]:
    """Attributes / calls that would load an external resource (src=, href=, url(), import)."""
    patterns = [
        r"""\b(?:src|href)\s*=\s*["']?(?!data:|#|javascript:)[a-z]+://""",
        r"""url\(\s*["']?(?:https?:)?//""",
        r"""\bimport\s*\(\s*["'](?:https?:)?//""",
        r"""fetch\(\s*["'](?!data:)""",
        r"""<link\b[^>]*\bhref\s*=""",
        r"""<script\b[^>]*\bsrc\s*=""",
    ]
    return [m.group(0) for p in patterns for m in re.finditer(p, html)]
