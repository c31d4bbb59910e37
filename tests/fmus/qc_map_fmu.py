"""Test FMU with a known return map: a hopping "plant" whose apex-to-apex map is x* + A (x - x*).

It offers the plant outputs the return map reads (``q[1..18]``, ``dq[1..18]``,
``contact[1..4]``) and the kick inputs (``kick_q[1..6]``, ``kick_dq[1..6]``, ``kick_count``):

* height ``q[3] = z0 + hop cos(2 pi t / apex_interval)``, ``dq[3]`` its derivative: an apex
  every ``apex_interval`` seconds, with all four ``contact`` false while ``q[3] > z0``;
* the map state ``x = (dq[1], dq[2], q[4], q[5], dq[4], dq[5])`` is constant between the
  bottoms of the hop; at every other bottom (even index: t = (2 j + 1/2) apex_interval) it
  jumps to ``x* + gain A (x - x*)`` (``A[1..36]`` row-major, ``x_star[1..6]``); at the other
  bottoms nothing happens. So the map from any apex to the apex two later is exactly
  ``x* + gain A (x - x*)``, whichever apex it starts from;
* a change of ``kick_count`` adds ``kick_q[4..5]`` to ``q[4..5]`` and ``kick_dq[1, 2, 4, 5]``
  to ``dq[1, 2, 4, 5]`` at the start of the next step (the yaw is 0: world = heading frame);
* with ``fall_time >= 0`` the height drops to 0 from that time on (a fall); with ``hop = 0``
  there is no apex (no trot).

canGetAndSetFMUstate: every value and the kick counter.
"""

import math

from quadcosim.fmu_shell import Block, BlockSlave

OUTPUT_DEPENDENCIES: dict[str, list[str]] = {}
CAN_GET_AND_SET_STATE = True

N = 6
#: positions of the map state in q (0-based) or dq
_STATE = (("dq", 0), ("dq", 1), ("q", 3), ("q", 4), ("dq", 3), ("dq", 4))


class QcMap(BlockSlave):
    """A hopping body with a known every-other-apex map (return-map tests)."""

    author = "quadcosim tests"
    description = "apex map x -> x* + gain A (x - x*)"

    def __init__(self, **kwargs) -> None:
        super().__init__(**kwargs)
        eye = [1.0 if i == j else 0.0 for i in range(N) for j in range(N)]
        self.add_block(Block("A", N * N, "parameter"), 0.0)
        self.values["A"][:] = [0.5 * e for e in eye]
        self.add_block(Block("x_star", N, "parameter"), 0.0)
        self.values["x_star"][:] = [0.01, -0.02, 0.003, -0.004, 0.05, -0.06]
        self.add_block(Block("x0", N, "parameter"), 0.0)
        self.values["x0"][:] = [0.05, 0.02, 0.01, 0.01, 0.1, 0.1]
        for name, start in (("gain", 1.0), ("hop", 0.02), ("z0", 0.4), ("apex_interval", 0.25),
                            ("fall_time", -1.0)):
            self.add_block(Block(name, None, "parameter"), start)
        self.add_block(Block("T", 12, "input"), 0.0)
        self.add_block(Block("kick_q", 6, "input"), 0.0)
        self.add_block(Block("kick_dq", 6, "input"), 0.0)
        self.add_block(Block("kick_count", None, "input", kind="Integer"), 0)
        self.add_block(Block("q", 18, "output"), 0.0)
        self.add_block(Block("dq", 18, "output"), 0.0)
        self.add_block(Block("contact", 4, "output", kind="Boolean"), True)
        self._t = 0.0
        self._kicks = 0

    def _put_map_state(self, x) -> None:
        v = self.values
        for (arr, i), xi in zip(_STATE, x, strict=True):
            v[arr][i] = xi

    def _map_state(self) -> list[float]:
        v = self.values
        return [float(v[arr][i]) for arr, i in _STATE]

    def _publish(self) -> None:
        v = self.values
        w = 2.0 * math.pi / v["apex_interval"][0]
        hop, z0 = v["hop"][0], v["z0"][0]
        z, vz = z0 + hop * math.cos(w * self._t), -hop * w * math.sin(w * self._t)
        if v["fall_time"][0] >= 0 and self._t >= v["fall_time"][0]:
            z, vz = 0.0, 0.0
        v["q"][2], v["dq"][2] = z, vz
        v["contact"][:] = not (z > z0)

    def exit_initialization_mode(self) -> None:
        self._put_map_state(self.values["x0"])
        self._kicks = int(self.values["kick_count"][0])
        self._publish()

    def do_step(self, current_time: float, step_size: float) -> bool:
        v = self.values
        if v["kick_count"][0] != self._kicks:
            self._kicks = int(v["kick_count"][0])
            q, dq = v["kick_q"], v["kick_dq"]
            x = self._map_state()
            self._put_map_state([x[0] + dq[0], x[1] + dq[1], x[2] + q[3], x[3] + q[4],
                             x[4] + dq[3], x[5] + dq[4]])
        tau = v["apex_interval"][0]
        t_next = current_time + step_size
        # bottoms at (b + 1/2) tau; every even one applies the map
        b0 = math.floor(current_time / tau - 0.5)
        b1 = math.floor(t_next / tau - 0.5)
        for b in range(b0 + 1, b1 + 1):
            if b % 2 == 0:
                x, xs = self._map_state(), v["x_star"]
                a, g = v["A"], v["gain"][0]
                self._put_map_state([xs[i] + g * sum(a[N * i + j] * (x[j] - xs[j])
                                                     for j in range(N)) for i in range(N)])
        self._t = t_next
        self._publish()
        return True

    def _get_fmu_state(self):
        return {"values": {k: a.copy() for k, a in self.values.items()}, "t": self._t,
                "kicks": self._kicks}

    def _set_fmu_state(self, state) -> None:
        for k, a in state["values"].items():
            self.values[k][:] = a
        self._t, self._kicks = state["t"], state["kicks"]
