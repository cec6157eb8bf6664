"""An engine's measured cylinder pressures (`cylinder_K/pressure`) joined to its crank samples (no rclpy).

An engine node (docs/engine.md) models each cylinder's pressure unless the bench streams it on that
cylinder's own topic. Each topic is paired with the crank samples by the one rule of a single
cylinder's `cylinder/pressure` (pressure_pairing.py), one `PressurePairing` per cylinder, in a chain: a
JointState sample goes to cylinder 1's pairing, leaves it with cylinder 1's pressure, goes to cylinder
2's, and so on, and it is solved when it leaves the last one. So:

- a cylinder whose topic has no pressure (none yet, or silent for `pressure_wait_s`) passes the sample
  on at once, and that cylinder runs on its model (counted `cylinder_K/pressure_stream_silent` once
  the stream had been seen);
- a cylinder whose topic streams but has no pressure stamped near enough drops the sample, counted
  `cylinder_K/pressure_unpaired`, for the whole engine: the block's loads need every cylinder;
- samples leave in arrival order, however the topics' messages interleave (each topic in its own stamp
  order, as the single rule takes it).

The angle/torque pair and a batch (a block of rows, no per-row stamp to pair by) take each cylinder's
latest pressure when it arrived within `stale_after_s`, as a single cylinder's do. A pressure that is
not finite or beyond what an engine gives is refused (`cylinder_K/pressure_non_finite`,
`cylinder_K/pressure_out_of_range`), the previous one kept.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np

from piston_vib_ros import topics
from piston_vib_ros.replay.inputs import Rejected, Sample, Samples, fresh_value, pressure_problem, stamp_to_ns
from piston_vib_ros.replay.pressure_pairing import UNPAIRED, PairingSettings, PressurePairing

Waiting = tuple[Sample, list[float | None]]  # a sample and its cylinders' pressures so far


class EnginePressures:
    """The chain of per-cylinder pairings (module docstring); `counters` keyed `cylinder_K/<reason>`."""

    def __init__(self, cylinders: int, pairing: PairingSettings, stale_after_s: float):
        self.cylinders = cylinders
        self.stale_after_s = float(stale_after_s)
        self._counts = [Counter[str]() for _ in range(cylinders)]
        self._stages = [PressurePairing[Waiting](pairing, count) for count in self._counts]
        self._latest: list[tuple[float, int] | None] = [None] * cylinders  # (p [Pa], arrival [ns])
        self._own: Counter[str] = Counter()  # the refusals, already under their cylinder's name

    @staticmethod
    def topic(k: int) -> str:
        """Cylinder k's pressure topic (1-based)."""
        return topics.cylinder_pressure_topic(k)

    @property
    def counters(self) -> Counter[str]:
        """Every cylinder's counts, keyed `cylinder_K/<reason>` (the reasons of pressure_pairing.py and inputs.py)."""
        out = Counter(self._own)
        for k, count in enumerate(self._counts, start=1):
            for reason, n in count.items():
                out[topics.cylinder_prefix(k) + reason] += n
        return out

    def unpaired(self) -> int:
        return sum(count[UNPAIRED] for count in self._counts)

    @property
    def waiting(self) -> int:
        return sum(stage.waiting for stage in self._stages)

    def reset(self) -> None:
        for stage in self._stages:
            stage.reset()
        self._latest = [None] * self.cylinders

    def handlers(self) -> dict[str, Callable[[Any, int], list[Sample]]]:
        """Each cylinder's pressure topic -> the call that takes one of its FluidPressure messages."""
        return {self.topic(k): partial(self.pressure, k) for k in range(1, self.cylinders + 1)}

    # ---- the chain ----------------------------------------------------------------------------

    def _from(self, stage: int, items: list[Waiting], arrival_ns: int) -> list[Sample]:
        """Samples that left stage `stage` - 1 (0: new ones) through the stages from `stage` on: those done."""
        for pairing in self._stages[stage:]:
            items = self._push(pairing, items, arrival_ns)
        return self._done(items)

    def _push(self, pairing: PressurePairing[Waiting], items: list[Waiting], arrival_ns: int) -> list[Waiting]:
        """`items` into one cylinder's pairing, in order: those that leave it now (earlier ones too)."""
        moved: list[Waiting] = []
        for item in items:
            moved += self._fill(pairing.add_sample(item[0].stamp_ns, item, arrival_ns))
        return moved

    @staticmethod
    def _done(items: list[Waiting]) -> list[Sample]:
        for sample, pressures in items:
            sample.cylinder_pressures_pa = pressures
        return [sample for sample, _ in items]

    @staticmethod
    def _fill(released: list[tuple[Waiting, float | None]]) -> list[Waiting]:
        for (_, pressures), p in released:
            pressures.append(p)
        return [item for item, _ in released]

    def add(self, samples: list[Sample], arrival_ns: int) -> list[Sample]:
        """JointState samples (after the single-cylinder pairing): the samples with every cylinder's pressure."""
        return self._from(0, [(s, []) for s in samples], arrival_ns)

    def pressure(self, k: int, msg: Any, arrival_ns: int) -> list[Sample]:
        """Hold cylinder k's valid pressure (a FluidPressure message); returns the samples done now."""
        return self.add_pressure(k, float(msg.fluid_pressure), stamp_to_ns(msg.header.stamp), arrival_ns)

    def add_pressure(self, k: int, p: float, stamp_ns: int, arrival_ns: int) -> list[Sample]:
        """Hold cylinder k's pressure p [Pa] stamped `stamp_ns` (0: stamped on arrival) if valid (raises
        Rejected if not); returns the samples done now."""
        problem = pressure_problem(p, self.topic(k))
        if problem is not None:
            reason, text = problem
            key = topics.cylinder_prefix(k) + reason
            self._own[key] += 1
            raise Rejected(key, text)
        self._latest[k - 1] = (p, arrival_ns)
        stamp = stamp_ns or arrival_ns
        before = self._fill(self._stages[k - 1].add_pressure(stamp, p, arrival_ns))
        return self._from(k, before, arrival_ns)

    def expire(self, now_ns: int) -> list[Sample]:
        """The samples whose wait for some cylinder's pressure is over by `now_ns` (the node's timer)."""
        items: list[Waiting] = []
        for pairing in self._stages:
            items = self._push(pairing, items, now_ns) + self._fill(pairing.expire(now_ns))
        return self._done(items)

    def finish(self, arrival_ns: int) -> list[Sample]:
        """End of input (a replay's last message arrived at `arrival_ns`): every waiting sample is decided
        with the pressures held, stage by stage."""
        items: list[Waiting] = []
        for pairing in self._stages:
            items = self._push(pairing, items, arrival_ns) + self._fill(pairing.finish())
        return self._done(items)

    def drop_waiting(self) -> int:
        """A node stopping: the waiting samples go undecided; returns how many."""
        return sum(stage.drop_waiting() for stage in self._stages)

    # ---- samples without a stamp to pair by ---------------------------------------------------

    def _fresh(self, k: int, arrival_ns: int) -> float | None:
        return fresh_value(self._latest[k - 1], arrival_ns, self.stale_after_s)

    def latest(self, sample: Sample, arrival_ns: int) -> Sample:
        """The angle/torque pair: each cylinder's latest fresh pressure (None: its model)."""
        sample.cylinder_pressures_pa = [self._fresh(k, arrival_ns) for k in range(1, self.cylinders + 1)]
        return sample

    def latest_for(self, samples: Samples, arrival_ns: int) -> Samples:
        """A batch: each cylinder's latest fresh pressure for every row (None: its model)."""
        n = len(samples)
        held = [self._fresh(k, arrival_ns) for k in range(1, self.cylinders + 1)]
        samples.cylinder_pressures_pa = [None if p is None else np.full(n, p) for p in held]
        return samples


__all__ = ["EnginePressures"]
