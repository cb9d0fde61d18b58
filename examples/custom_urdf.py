"""Any arm from a URDF file, pressing on a user-defined contact law.

Two extension points in one run:

1. The robot is loaded by **path**, as for an arm of your own: here the UR5
   URDF shipped with example-robot-data (located through
   ``load_robot("ur5").urdf_path`` and ``.package_dirs`` so that the example
   runs anywhere; put your own ``.urdf`` and its mesh folder in their place).
   ``package_dirs`` is the *parent* of the folder a ``package://`` URI names;
   meshes only matter for the animation, the dynamics come from the URDF's
   inertias. The library knows nothing about a URDF given by path: give the
   contact ``frame`` and, since the arm's zero posture is stretched out
   (singular), an initial configuration ``q0`` on the path start.
2. The contact is the stiffening foam of ``examples/custom_contact.py`` (a
   :class:`~ttcaf_pin.contact.ContactModel` subclass registered as
   ``"foam"``), used by name in the scenario like a built-in law.

The foam pad lies on a slope: its outward normal is written ``[0, -1, 3]``
(18.4 degrees from vertical); a scenario normalises a non-zero normal. The
tool slides 12 cm up the slope and back in 10 s, pressing 5 + 2 sin(pi t) N.

Estimator: the momentum observer. Why: the foam's stiffness grows fourfold
over the force range and the momentum observer needs no tuning for that; the
fuzzy estimator also works here with the gain raised (``--estimator fuzzy``:
5e4, as in ``ur5_table.toml``), the paper's gain of 1000 does not (38 %).

Run: ``python examples/custom_urdf.py [--out DIR] [--duration S] [--no-animation]
[--estimator momentum|fuzzy] [--print-toml]``
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))  # for custom_contact

from custom_contact import Foam  # noqa: E402  (importing it registers "foam")

from ttcaf_pin.cli import guarded  # noqa: E402
from ttcaf_pin.reference import inverse_kinematics  # noqa: E402
from ttcaf_pin.robot import load_robot  # noqa: E402
from ttcaf_pin.scenario import Scenario  # noqa: E402

SURFACE_POINT = [0.45, 0.0, 0.2]
NORMAL = [0.0, -1.0, 3.0]  # outward, not unit: the scenario normalises it
SLOPE = np.array([0.0, 3.0, 1.0]) / np.sqrt(10.0)  # up the slope, in the plane
START = (np.array(SURFACE_POINT) - 0.06 * SLOPE).tolist()
END = (np.array(SURFACE_POINT) + 0.06 * SLOPE).tolist()
#: A bent-elbow seed with the tool pointing down (the UR arms' usual posture).
SEED = [0.0, -1.2, 1.5, -1.87, -1.57, 0.0]


def urdf_scenario(duration: float = 10.0, estimator: dict | None = None) -> Scenario:
    ur5 = load_robot("ur5")  # only to find the URDF file and its mesh folder
    urdf, package_dirs = str(ur5.urdf_path), [str(d) for d in ur5.package_dirs]

    # q0 on the path start, tool pointing down: inverse kinematics on the
    # arm loaded from the file (the same model the scenario will build).
    arm = load_robot(urdf, "tool0", package_dirs=package_dirs)
    seed = arm.q_from_angles(SEED)
    R_down = arm.frame_pose(seed).rotation
    q0 = arm.angles_from_q(inverse_kinematics(arm, START, R_down, seed)).tolist()

    return Scenario.from_dict(
        {
            "name": "custom-urdf-foam",
            "duration": duration,
            "robot": {"urdf": urdf, "package_dirs": package_dirs, "frame": "tool0", "q0": q0},
            "surface": {"point": SURFACE_POINT, "normal": NORMAL},
            # The user law, by its registered name, with its own parameters:
            # k = 2000 N/m at small strain, four times stiffer at d0 = 4 mm.
            "environment": {"model": Foam.name, "stiffness": 2000.0, "d0": 0.004, "damping": 0.5},
            "task": {
                "start": START,
                "end": END,
                "period": 10.0,
                "force": {"offset": 5.0, "amplitude": 2.0, "frequency": 0.5},
                "orientation": "keep",  # the rotation at q0 (tool down, from R_down)
            },
            "controller": {"type": "ttcaf"},
            "estimator": estimator or {"type": "momentum"},
        }
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="ttcaf-out/custom_urdf", help="output folder")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated time (s)")
    ap.add_argument("--no-animation", action="store_true", help="skip animation.html")
    ap.add_argument("--estimator", choices=["momentum", "fuzzy"], default="momentum")
    ap.add_argument("--print-toml", action="store_true", help="print the scenario as TOML")
    args = ap.parse_args(argv)
    est = {"type": "momentum"} if args.estimator == "momentum" else {"type": "fuzzy", "gain": 5e4}

    def run() -> None:  # errors become one "error: ..." line and exit 2 (3: diverged)
        sc = urdf_scenario(args.duration, est)
        if args.print_toml:
            print(sc.to_toml())
        result = sc.run()
        result.save(args.out, animation=not args.no_animation)
        m = result.metrics
        print(result.summary())
        print(f"contact model {m['contact_model']!r} {m['contact_params']}")
        print(f"wrote {Path(args.out) / 'metrics.json'}")

    return guarded(run)


if __name__ == "__main__":
    sys.exit(main())
