"""franka-sim with an offline scene, recording the true contact force on the side.

Runs in franka-sim's own environment (it pins its own numpy and MuJoCo, so it
never shares a venv with ttcaf-pin), as a robot would run: a separate process
that speaks Franka's protocol on port 1337. Before the server starts,
``$FR3_MJCF`` is pointed at ``--scene`` (an MJCF from
``tools/franka_sim_scene.py``: no download), and the simulator's state
publication is wrapped to record, at every physics step, the contact force
between the scene's ``surface`` geom and the arm (MuJoCo's constraint solver,
``mj_contactForce``) with the host's ``time.monotonic()``.

``--force-log FILE`` receives rows of 6 float64 (little endian):
``t_monotonic`` (s), the simulator's time (s), the normal force (N, >= 0) and
the force the arm applies to the surface (3, world, N), flushed every 20
rows. SIGTERM or SIGINT flushes the log and leaves at once (exit 0).

    franka-sim-venv/bin/python tools/franka_sim_server.py --scene scene.xml \\
        --force-log force.bin -- --enforce-motion-limits --no-gripper
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
import time

ROW = 6  # float64 per row
FLUSH_EVERY = 20


class ForceRecorder:
    """Appends one row per physics step to a binary file (see the module doc)."""

    def __init__(self, path: str):
        import numpy as np

        self._np = np
        self._fh = open(path, "wb")  # noqa: SIM115 (closed by close())
        self._lock = threading.Lock()
        self._rows: list = []
        self._sid = None
        self._f6 = np.zeros(6)

    def sample(self, model, data) -> None:
        import mujoco

        np = self._np
        if self._sid is None:
            self._sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "surface")
        f_n, f_w = 0.0, np.zeros(3)
        for i in range(data.ncon):
            c = data.contact[i]
            if self._sid not in (c.geom1, c.geom2):
                continue
            mujoco.mj_contactForce(model, data, i, self._f6)
            frame = np.asarray(c.frame).reshape(3, 3)
            on_2 = frame.T @ self._f6[:3]  # force on geom2 from geom1, world axes
            on_arm = on_2 if c.geom1 == self._sid else -on_2
            f_n += float(self._f6[0])
            f_w -= on_arm  # what the arm applies to the surface
        row = (time.monotonic(), float(data.time), f_n, *f_w.tolist())
        with self._lock:
            self._rows.append(row)
            if len(self._rows) >= FLUSH_EVERY:
                self._flush()

    def _flush(self) -> None:
        if self._rows and not self._fh.closed:
            self._fh.write(self._np.asarray(self._rows, dtype="<f8").tobytes())
            self._fh.flush()
        self._rows = []

    def close(self) -> None:
        with self._lock:
            self._flush()
            self._fh.close()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--scene", required=True, help="MJCF of the arm and the surface")
    ap.add_argument("--force-log", required=True, help="binary rows of the true contact force")
    ap.add_argument("server_args", nargs="*", help="arguments of franka-sim's server (after --)")
    a = ap.parse_args(argv)
    os.environ["FR3_MJCF"] = os.path.abspath(a.scene)

    from franka_sim import mujoco_franka_sim as mfs
    from franka_sim import run_server

    rec = ForceRecorder(a.force_log)
    publish = mfs.MujocoFrankaSim._read_and_publish_state

    def publish_and_record(self):
        publish(self)
        rec.sample(self.model, self.data)

    mfs.MujocoFrankaSim._read_and_publish_state = publish_and_record

    def leave(signum, frame):
        rec.close()
        print(f"franka_sim_server: signal {signum}, force log closed", flush=True)
        os._exit(0)

    signal.signal(signal.SIGTERM, leave)
    signal.signal(signal.SIGINT, leave)
    sys.argv = ["franka-sim", *a.server_args]
    try:
        run_server.main()
    finally:
        rec.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
