"""Input messages of a recording -> crank samples, many messages per numpy operation.

The vectorised twin of `inputs.InputAssembler` for offline replay: the same rules, applied to
all the input messages of an MCAP chunk at once, in arrival (file) order. JointState, Float64
angle/torque pairs and FluidPressure are decoded in bulk (`mcap_io.cdr`); the rare batch
messages go through `InputAssembler.batch` itself, with the held pressure handed over. The
held angle and pressure carry from one chunk to the next. Tests check that this gives exactly
the samples InputAssembler gives message by message.

Rules mirrored (see inputs.py): JointState takes the first joint named `joint_name`
(`joint_missing` otherwise), position/effort must match name's length and velocity be empty or
match (`length_mismatch`), a zero stamp is replaced by the arrival time (`stamped_on_arrival`),
an empty velocity means "derive omega"; a torque pairs with the latest angle if it arrived
within `stale_after_s` (`torque_without_angle` otherwise) and is stamped on arrival; a valid
pressure (`pressure_non_finite`, `pressure_out_of_range` otherwise) becomes the held pressure,
attached to later torque and batch samples while it is fresh, and goes into the same
`PressurePairing` as InputAssembler's, which pairs JointState samples by stamp. While pressure
streams (or samples wait), the JointState samples and pressures of a chunk go through the
pairing one by one in file order; a sample let go by a later message belongs to that message
(its outputs follow it), as in the node; the samples still waiting at the end of the file
are decided with the pressures held (`assemble(..., last=True)`), as the node's timer decides
them once their wait is over. A chunk in which every sample finds a pressure of its own stamp
already arrived (a bench stamping both alike) is paired at once (`exact_in_order`).
"""

from __future__ import annotations

import dataclasses
from collections import Counter
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from piston_vib_core.core_types import in_limits
from piston_vib_ros import topics
from piston_vib_ros.bag import cdr
from piston_vib_ros.bag.records import MessageTable
from piston_vib_ros.replay.inputs import InputAssembler, Rejected
from piston_vib_ros.replay.pressure_pairing import DEFAULT_PAIRING, PairingSettings, PressurePairing

KIND_JOINT_STATE, KIND_ANGLE, KIND_TORQUE, KIND_PRESSURE, KIND_BATCH = range(5)
KIND_OF_SUFFIX = {
    topics.JOINT_STATE_TOPIC: KIND_JOINT_STATE,
    topics.ANGLE_TOPIC: KIND_ANGLE,
    topics.TORQUE_TOPIC: KIND_TORQUE,
    topics.PRESSURE_TOPIC: KIND_PRESSURE,
    topics.BATCH_TOPIC: KIND_BATCH,
}
SOURCE_OF_KIND = {KIND_JOINT_STATE: "joint_state", KIND_TORQUE: "pair", KIND_BATCH: "batch"}


@dataclass
class SampleBlock:
    """Samples of one chunk, in order; `message` is the input message (table row) of each."""

    message: NDArray[np.intp]
    stamp_ns: NDArray[np.int64]
    theta_rad: NDArray[np.float64]
    torque_n_m: NDArray[np.float64]
    omega_rad_s: NDArray[np.float64]  # NaN where `has_omega` is False
    has_omega: NDArray[np.bool_]
    pressure_pa: NDArray[np.float64]  # NaN where `has_pressure` is False
    has_pressure: NDArray[np.bool_]
    batch: NDArray[np.bool_]  # the sample came from a crank/batch message
    t_column_s: NDArray[np.float64]  # batch samples: the t value to echo (NaN otherwise)

    def __len__(self) -> int:
        return int(self.stamp_ns.size)


def _empty_block() -> SampleBlock:
    f = np.empty(0)
    b = np.empty(0, bool)
    return SampleBlock(np.empty(0, np.intp), np.empty(0, np.int64), f, f, f, b, f, b, b, f)


def concat_blocks(blocks: list[SampleBlock]) -> SampleBlock:
    if not blocks:
        return _empty_block()
    if len(blocks) == 1:
        return blocks[0]
    names = SampleBlock.__dataclass_fields__
    return SampleBlock(**{n: np.concatenate([getattr(b, n) for b in blocks]) for n in names})


def _batch_message(layout: cdr.Layout, data: NDArray[np.float64]) -> Any:
    """A duck-typed Float64MultiArray for InputAssembler.batch."""
    dims = [SimpleNamespace(label=lb, size=s, stride=st) for lb, s, st in layout.info["dims"]]  # type: ignore[attr-defined]
    return SimpleNamespace(layout=SimpleNamespace(dim=dims, data_offset=layout.info["data_offset"]), data=data)


class BulkAssembler:
    """Chunk-at-a-time InputAssembler: `assemble(table, kinds)` -> SampleBlock."""

    def __init__(
        self,
        joint_name: str = topics.DEFAULT_JOINT_NAME,
        stale_after_s: float = 0.5,
        pairing: PairingSettings = DEFAULT_PAIRING,
    ):
        self.joint_name = joint_name
        self.stale_after_s = float(stale_after_s)
        self.counters: Counter[str] = Counter()
        self.angle: tuple[float, int] | None = None  # (theta [rad], arrival [ns]), carried across chunks
        self.pressure: tuple[float, int] | None = None  # (p [Pa], arrival [ns])
        self._batch = InputAssembler(joint_name, stale_after_s)
        # JointState samples waiting for their pressure carry over chunks: (stamp, theta, torque, omega, has omega)
        self.pairing: PressurePairing[tuple[int, float, float, float, bool]] = PressurePairing(pairing, self.counters)

    # -- held values ----------------------------------------------------------------------------
    def _held(
        self,
        is_source: NDArray[np.bool_],
        values: NDArray[np.float64],
        arrival: NDArray[np.int64],
        carried: tuple[float, int] | None,
    ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
        """Per message: the latest source value strictly before it (value, arrival, exists)."""
        n = is_source.size
        idx = np.where(is_source, np.arange(n), -1)
        last = np.maximum.accumulate(np.concatenate(([-1], idx)))[:-1]  # strictly before
        have = last >= 0
        value = np.where(have, values[np.maximum(last, 0)], np.nan)
        when = np.where(have, arrival[np.maximum(last, 0)], 0)
        if carried is not None:
            value = np.where(have, value, carried[0])
            when = np.where(have, when, carried[1])
            have = np.ones(n, bool)
        return value, when, have

    def _fresh(self, have: NDArray[np.bool_], when: NDArray[np.int64], arrival: NDArray[np.int64]) -> NDArray[np.bool_]:
        return have & ~((arrival - when) > self.stale_after_s * 1e9)

    # -- decoding -------------------------------------------------------------------------------
    def decode_scalars(self, type_name: str, field: str, table: MessageTable, rows: NDArray[np.intp]) -> tuple:
        """(value, valid, header stamp [ns] or 0) per row of a one-value message type."""
        out = np.full(rows.size, np.nan)
        ok = np.zeros(rows.size, bool)
        stamp = np.zeros(rows.size, np.int64)
        if rows.size:
            res = cdr.decode_many(type_name, table.buf, table.data_offset[rows], table.data_size[rows])
            for group in res.groups:
                out[group.index] = group.values[field]
                ok[group.index] = True
                if "sec" in group.values:
                    stamp[group.index] = cdr.stamp_ns(group.values)
            if res.bad.size:
                self.counters["malformed"] += int(res.bad.size)
        return out, ok, stamp

    def assemble(self, table: MessageTable, kinds: NDArray[np.int8], last: bool = False) -> SampleBlock:
        """Samples of the input messages `table` (file order); kinds[i] is message i's KIND_*.
        `last`: the recording ends with this chunk, so the JointState samples still waiting for
        a pressure are decided with those held (their outputs follow the chunk's last message)."""
        n = len(table)
        if n == 0:
            return _empty_block()
        arrival = table.log_time
        # Float64 angle/torque and FluidPressure values
        is_angle = kinds == KIND_ANGLE
        is_torque = kinds == KIND_TORQUE
        is_pressure = kinds == KIND_PRESSURE
        f64_rows = np.flatnonzero(is_angle | is_torque)
        f64_val, f64_ok, _ = self.decode_scalars(topics.TYPE_FLOAT64, "data", table, f64_rows)
        scalar = np.full(n, np.nan)
        scalar_ok = np.zeros(n, bool)
        scalar[f64_rows], scalar_ok[f64_rows] = f64_val, f64_ok
        p_rows = np.flatnonzero(is_pressure)
        p_val, p_ok, p_stamp = self.decode_scalars(topics.TYPE_FLUID_PRESSURE, "fluid_pressure", table, p_rows)
        scalar[p_rows], scalar_ok[p_rows] = p_val, p_ok
        stamp_of = np.zeros(n, np.int64)
        stamp_of[p_rows] = np.where(p_stamp == 0, arrival[p_rows], p_stamp)  # unstamped: on arrival
        p_valid = is_pressure & scalar_ok & in_limits("pressure_pa", scalar)
        n_bad_p = int((is_pressure & scalar_ok & ~np.isfinite(scalar)).sum())
        if n_bad_p:
            self.counters["pressure_non_finite"] += n_bad_p
        n_far_p = int((is_pressure & scalar_ok & ~p_valid).sum()) - n_bad_p
        if n_far_p:
            self.counters["pressure_out_of_range"] += n_far_p
        angle_src = is_angle & scalar_ok
        a_val, a_when, a_have = self._held(angle_src, scalar, arrival, self.angle)
        p_held, p_when, p_have = self._held(p_valid, scalar, arrival, self.pressure)
        p_fresh = self._fresh(p_have, p_when, arrival)

        blocks: list[tuple[NDArray[np.intp], SampleBlock]] = []  # (input rows, their samples)
        # crank/torque: pairs with the held angle
        t_rows = np.flatnonzero(is_torque & scalar_ok)
        if t_rows.size:
            fresh = self._fresh(a_have[t_rows], a_when[t_rows], arrival[t_rows])
            if (~fresh).any():
                self.counters["torque_without_angle"] += int((~fresh).sum())
            rows = t_rows[fresh]
            blocks.append((rows, self._singles(rows, arrival[rows], a_val[rows], scalar[rows], None, p_fresh, p_held)))
        # JointState
        js_rows = np.flatnonzero(kinds == KIND_JOINT_STATE)
        if js_rows.size or self.pairing.waiting or p_valid.any():  # every valid pressure goes into the pairing
            no_p = np.zeros(n, bool)  # JointState samples pair by stamp, below
            if js_rows.size:
                rows, js_block = self._joint_states(table, js_rows, arrival, no_p, p_held)
            else:
                rows, js_block = np.empty(0, np.intp), _empty_block()
            blocks.append((rows, self._paired(_reorder(js_block), p_valid, stamp_of, scalar, arrival, last)))
        # crank/batch: few messages with many samples each; InputAssembler.batch does the work
        b_rows = np.flatnonzero(kinds == KIND_BATCH)
        for row in b_rows.tolist():
            block = self._one_batch(table, row, int(arrival[row]), p_fresh[row], p_held[row], p_when[row])
            if block is not None:
                blocks.append((np.array([row]), block))
        # carry the held values into the next chunk
        if angle_src.any():
            i = int(np.flatnonzero(angle_src)[-1])
            self.angle = (float(scalar[i]), int(arrival[i]))
        if p_valid.any():
            i = int(np.flatnonzero(p_valid)[-1])
            self.pressure = (float(scalar[i]), int(arrival[i]))
        # back into message order (a batch message's samples stay together)
        return _reorder(concat_blocks([b for _, b in blocks]))

    def _paired(
        self,
        js: SampleBlock,
        p_valid: NDArray[np.bool_],
        p_stamp: NDArray[np.int64],
        p_value: NDArray[np.float64],
        arrival: NDArray[np.int64],
        last: bool,
    ) -> SampleBlock:
        """JointState samples (in message order) through the pressure pairing with the chunk's
        valid pressures, message by message as InputAssembler sees them."""
        pairing = self.pairing
        streaming = bool(js.message.size) and pairing.streaming(int(arrival[js.message].min()))
        if not p_valid.any() and not pairing.waiting and not streaming:
            return js  # no pressure streaming: every sample goes on without one
        rows = np.flatnonzero(p_valid)
        exact = pairing.exact_in_order(
            rows, p_stamp[rows], p_value[rows], arrival[rows], js.message, js.stamp_ns, arrival[js.message]
        )
        if exact is not None:  # each sample's own pressure came before it: all at once, nothing waits
            return dataclasses.replace(js, pressure_pa=exact, has_pressure=np.ones(len(js), bool))
        p_rows = rows.tolist()
        released: list[tuple[int, tuple[int, float, float, float, bool], float | None]] = []  # (row, sample, p)
        j = 0
        n_js = len(js)
        msg = js.message.tolist()
        for row in sorted([*p_rows, *msg]) if p_rows else msg:
            t = int(arrival[row])
            if j < n_js and msg[j] == row:
                sample = (
                    int(js.stamp_ns[j]),
                    float(js.theta_rad[j]),
                    float(js.torque_n_m[j]),
                    float(js.omega_rad_s[j]),
                    bool(js.has_omega[j]),
                )
                out = pairing.add_sample(sample[0], sample, t)
                j += 1
            else:
                out = pairing.add_pressure(int(p_stamp[row]), float(p_value[row]), t)
            released.extend((row, s, p) for s, p in out)
        if last and len(arrival):
            released.extend((len(arrival) - 1, s, p) for s, p in pairing.finish())
        k = len(released)
        if not k:
            return _empty_block()
        rows_out = np.array([r for r, _, _ in released], np.intp)
        stamp, theta, torque, omega, has_omega = (np.array(c) for c in zip(*(s for _, s, _ in released), strict=True))
        p = np.array([np.nan if q is None else q for _, _, q in released])
        return SampleBlock(
            rows_out,
            stamp.astype(np.int64),
            theta.astype(float),
            torque.astype(float),
            omega.astype(float),
            has_omega.astype(bool),
            p,
            ~np.isnan(p),
            np.zeros(k, bool),
            np.full(k, np.nan),
        )

    def _singles(
        self,
        rows: NDArray[np.intp],
        stamp: NDArray[np.int64],
        theta: NDArray[np.float64],
        torque: NDArray[np.float64],
        omega: NDArray[np.float64] | None,
        p_fresh: NDArray[np.bool_],
        p_held: NDArray[np.float64],
    ) -> SampleBlock:
        k = rows.size
        has_p = p_fresh[rows]
        return SampleBlock(
            rows.astype(np.intp),
            np.asarray(stamp, np.int64),
            np.asarray(theta, float),
            np.asarray(torque, float),
            np.full(k, np.nan) if omega is None else np.asarray(omega, float),
            np.zeros(k, bool) if omega is None else np.ones(k, bool),
            np.where(has_p, p_held[rows], np.nan),
            has_p,
            np.zeros(k, bool),
            np.full(k, np.nan),
        )

    def _joint_states(
        self,
        table: MessageTable,
        rows: NDArray[np.intp],
        arrival: NDArray[np.int64],
        p_fresh: NDArray[np.bool_],
        p_held: NDArray[np.float64],
    ) -> tuple[NDArray[np.intp], SampleBlock]:
        res = cdr.decode_many(topics.TYPE_JOINT_STATE, table.buf, table.data_offset[rows], table.data_size[rows])
        if res.bad.size:
            self.counters["malformed"] += int(res.bad.size)
        parts: list[SampleBlock] = []
        for group in res.groups:
            info = group.layout.info
            names: list[str] = info["names"]  # type: ignore[assignment]
            n = len(names)
            if self.joint_name not in names:
                self.counters["joint_missing"] += group.index.size
                continue
            n_pos, n_vel, n_eff = int(info["n_pos"]), int(info["n_vel"]), int(info["n_eff"])  # type: ignore[call-overload]
            if n_pos != n or n_eff != n or n_vel not in (0, n):
                self.counters["length_mismatch"] += group.index.size
                continue
            j = names.index(self.joint_name)
            k = group.index.size
            cols = {name: np.asarray(group.values[name]).reshape(k, -1)[:, j] for name in ("position", "effort")}
            if n_vel:
                cols["velocity"] = np.asarray(group.values["velocity"]).reshape(k, -1)[:, j]
            msg_rows = rows[group.index]
            stamp = cdr.stamp_ns(group.values)
            zero = stamp == 0
            if zero.any():
                self.counters["stamped_on_arrival"] += int(zero.sum())
                stamp = np.where(zero, arrival[msg_rows], stamp)
            omega = cols.get("velocity")
            parts.append(self._singles(msg_rows, stamp, cols["position"], cols["effort"], omega, p_fresh, p_held))
        block = concat_blocks(parts)
        return block.message, block

    def _one_batch(
        self, table: MessageTable, row: int, arrival: int, fresh: bool, held: float, when: int
    ) -> SampleBlock | None:
        data = table.buf[int(table.data_offset[row]) : int(table.data_offset[row] + table.data_size[row])].data
        try:
            layout = cdr.parse_layout(topics.TYPE_FLOAT64_MULTI_ARRAY, data)
        except cdr.CdrError:
            self.counters["malformed"] += 1
            return None
        offset, _, count = layout.values.get("data", (0, "<f8", 0))
        values = np.frombuffer(data, "<f8", count=count, offset=offset) if count else np.empty(0)
        asm = self._batch
        asm.stale_after_s = self.stale_after_s
        asm._pressure = (held, when) if fresh else None  # the held pressure, as InputAssembler holds it
        try:
            samples = asm.batch(_batch_message(layout, values), arrival)
        except Rejected as exc:
            self.counters[exc.reason] += 1
            return None
        k = len(samples)
        has_omega = samples.omega_rad_s is not None
        has_p = samples.pressure_pa is not None
        return SampleBlock(
            np.full(k, row, np.intp),
            samples.stamp_ns,
            samples.theta_rad,
            samples.torque_n_m,
            samples.omega_rad_s if has_omega else np.full(k, np.nan),  # type: ignore[arg-type]
            np.full(k, has_omega),
            samples.pressure_pa if has_p else np.full(k, np.nan),  # type: ignore[arg-type]
            np.full(k, has_p),
            np.ones(k, bool),
            samples.t_column_s if samples.t_column_s is not None else np.full(k, np.nan),
        )


def _reorder(block: SampleBlock) -> SampleBlock:
    """Samples sorted by their input message (stable: a batch keeps its row order)."""
    order = np.argsort(block.message, kind="stable")
    names = SampleBlock.__dataclass_fields__
    return SampleBlock(**{n: getattr(block, n)[order] for n in names})
