"""The node's logic without ROS: validation, counters, gaps, time origin, chunk independence."""

from __future__ import annotations

import numpy as np
import pytest

import piston_vib_core as pv
from piston_vib_core.results.validity import WARNING_PREFIX
from piston_vib_core.stream import make_stream
from piston_vib_ros.replay.pipeline import DynamicsPipeline

SEED = pv.PistonParams()


def crank_samples(n: int, start_ns: int = 1_765_000_000_000_000_000, rate_hz: float = 2000.0) -> dict[str, np.ndarray]:
    stamps = start_ns + (np.arange(n) * (1e9 / rate_hz)).astype(np.int64)
    t = (stamps - stamps[0]) * 1e-9
    theta = np.mod(2 * np.pi * 50 * t, 2 * np.pi)
    return {"stamp_ns": stamps, "theta_rad": theta, "torque_n_m": 5 + 20 * np.sin(theta) ** 2}


def test_equals_the_core_stream_on_relative_time() -> None:
    s = crank_samples(4000)
    res = DynamicsPipeline(SEED).process(**s)
    ref = make_stream(SEED).process((s["stamp_ns"] - s["stamp_ns"][0]) * 1e-9, s["theta_rad"], s["torque_n_m"])
    np.testing.assert_array_equal(res.stamp_ns, s["stamp_ns"])
    np.testing.assert_array_equal(res.output.x_m, ref.x_m)
    np.testing.assert_array_equal(res.output.y_m, ref.y_m)


def test_any_split_gives_the_same_outputs() -> None:
    s = crank_samples(3000)
    whole = DynamicsPipeline(SEED).process(**s)
    p = DynamicsPipeline(SEED)
    parts = [p.process(**{k: v[i : i + 37] for k, v in s.items()}) for i in range(0, 3000, 37)]
    x = np.concatenate([r.output.x_m for r in parts])
    np.testing.assert_allclose(x, whole.output.x_m, rtol=0, atol=1e-12 * np.abs(whole.output.x_m).max())


def test_bad_rows_are_dropped_and_counted() -> None:
    s = crank_samples(10)
    s["torque_n_m"][3] = np.nan
    s["theta_rad"][4] = np.inf
    s["stamp_ns"][6] = s["stamp_ns"][2]  # backwards
    s["stamp_ns"][8] = s["stamp_ns"][7]  # repeated
    p = DynamicsPipeline(SEED)
    res = p.process(**s)
    assert res.dropped == {"non_finite": 2, "stamp_not_increasing": 2}
    assert len(res) == 6 and np.isfinite(res.output.x_m).all()
    assert p.counters["accepted"] == 6
    late = p.process(s["stamp_ns"][:1], [0.0], [1.0])  # older than everything accepted
    assert len(late) == 0 and p.counters["stamp_not_increasing"] == 3


def test_long_gap_restarts_from_rest_with_a_new_origin() -> None:
    s = crank_samples(200)
    p = DynamicsPipeline(SEED, max_gap_s=0.5)
    p.process(**s)
    later = crank_samples(100, start_ns=int(s["stamp_ns"][-1]) + 2_000_000_000)
    res = p.process(**later)
    assert p.counters["gap_restarts"] == 1 and "restarted" in res.events[0]
    fresh = DynamicsPipeline(SEED).process(**later)
    np.testing.assert_array_equal(res.output.x_m, fresh.output.x_m)


def test_ragged_and_invalid_configuration_raise() -> None:
    with pytest.raises(ValueError, match="shape"):
        DynamicsPipeline(SEED).process([1, 2, 3], [0.0, 1.0], [1.0, 1.0, 1.0])
    with pytest.raises(ValueError, match="max_gap_s"):
        DynamicsPipeline(SEED, max_gap_s=0)
    with pytest.raises(ValueError, match="unknown model"):
        DynamicsPipeline(SEED, model="nope")


def test_single_sample_path_equals_the_array_path() -> None:
    rng = np.random.default_rng(9)
    s = crank_samples(3000)
    s["stamp_ns"] = s["stamp_ns"] + rng.integers(-20_000, 20_000, s["stamp_ns"].size)  # jittered stamps
    s["torque_n_m"][[5, 50]] = np.nan
    s["stamp_ns"][100] = s["stamp_ns"][99]
    s["stamp_ns"][2000:] += 3_000_000_000  # a gap that restarts the state
    arr, one = DynamicsPipeline(SEED), DynamicsPipeline(SEED)
    whole = arr.process(**s)
    singles = [one.process_one(int(a), float(b), float(c)) for a, b, c in zip(*s.values(), strict=True)]
    kept = [r for r in singles if not isinstance(r, str)]
    assert [r for r in singles if isinstance(r, str)] == ["non_finite", "non_finite", "stamp_not_increasing"]
    assert dict(one.counters) == dict(arr.counters)
    got = np.array(kept)
    ref = np.column_stack([whole.output.fx_n, whole.output.fy_n, whole.output.x_m, whole.output.y_m])
    for col in range(4):
        np.testing.assert_allclose(got[:, col], ref[:, col], rtol=0, atol=1e-12 * np.abs(ref[:, col]).max())


def test_a_jump_back_longer_than_max_gap_is_a_new_run() -> None:
    """A bench that restarts its clock (or a looped log) starts again; a small step back is dropped."""
    first = crank_samples(300)
    again = crank_samples(200, start_ns=int(first["stamp_ns"][0]) - 5_000_000_000)  # 5 s earlier
    both = {k: np.concatenate((first[k], again[k])) for k in first}
    arr, one = DynamicsPipeline(SEED, max_gap_s=0.5), DynamicsPipeline(SEED, max_gap_s=0.5)
    res = arr.process(**both)
    singles = [one.process_one(int(a), float(b), float(c)) for a, b, c in zip(*both.values(), strict=True)]
    assert len(res) == 500 and arr.counters["stamp_jump_restarts"] == 1
    assert sum("jumped back" in e for e in res.events) == 1
    assert dict(one.counters) == dict(arr.counters)
    fresh = DynamicsPipeline(SEED).process(**again)
    np.testing.assert_array_equal(res.output.x_m[300:], fresh.output.x_m)
    np.testing.assert_allclose([s[2] for s in singles[300:]], fresh.output.x_m, rtol=1e-12)
    small = arr.process(again["stamp_ns"][-1:] - 100_000_000, [0.0], [1.0])  # 0.1 s back: a bad stamp
    assert len(small) == 0 and arr.counters["stamp_not_increasing"] == 1


def test_one_sample_and_array_paths_apply_the_same_rules() -> None:
    """Every rule fires (NaN, backwards, repeated, gap, jump back, jump then backwards): the
    plain-float path, the whole array and arrays of 3 give the same accepted rows, outputs,
    counters and events."""
    s = crank_samples(60)
    st = s["stamp_ns"]
    s["torque_n_m"][5] = np.nan
    st[9] = st[8]  # repeated
    st[12] = st[10]  # backwards
    st[20:] += 2_000_000_000  # gap
    st[35:] -= 5_000_000_000  # jump back: a new run
    st[37] = st[36] - 1000  # backwards inside the new run
    st[50:] += 700_000_000  # another gap
    one = DynamicsPipeline(SEED)
    rows, x, events = [], [], []
    for i in range(st.size):
        out = one.process_one(int(st[i]), float(s["theta_rad"][i]), float(s["torque_n_m"][i]))
        events += one.last_events
        if not isinstance(out, str):
            rows.append(i)
            x.append(out[2])
    whole = DynamicsPipeline(SEED)
    res = whole.process(**s)
    parts = DynamicsPipeline(SEED)
    chunks = [parts.process(**{k: v[i : i + 3] for k, v in s.items()}) for i in range(0, st.size, 3)]
    assert res.index.tolist() == rows
    assert np.concatenate([c.index + 3 * k for k, c in enumerate(chunks)]).tolist() == rows
    np.testing.assert_allclose(res.output.x_m, x, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(np.concatenate([c.output.x_m for c in chunks]), x, rtol=1e-9, atol=1e-15)
    # the time rules' events (a seed run's validity warning comes once per path, where each sees it first)
    timing = [e for e in events if not e.startswith(WARNING_PREFIX)]
    assert [e for e in res.events if not e.startswith(WARNING_PREFIX)] == timing
    assert [e for c in chunks for e in c.events if not e.startswith(WARNING_PREFIX)] == timing and len(timing) == 3
    for p in (whole, parts):
        assert p.counters == one.counters
    assert one.counters["non_finite"] == 1 and one.counters["stamp_not_increasing"] == 3
    assert one.counters["gap_restarts"] == 2 and one.counters["stamp_jump_restarts"] == 1


def test_a_seed_run_outside_its_range_of_validity_says_so_once() -> None:
    """The seed's springs let x and y go anywhere: the first out-of-range output gives one event
    naming why (per parameter set), on the array path and the one-sample path alike."""
    s = crank_samples(400)
    pressure = np.full(400, 40e5)  # engine excitation: kN of gas force on a spring of 49 N/m
    arr = DynamicsPipeline(SEED)
    first = arr.process(s["stamp_ns"][:200], s["theta_rad"][:200], s["torque_n_m"][:200], pressure_pa=pressure[:200])
    again = arr.process(s["stamp_ns"][200:], s["theta_rad"][200:], s["torque_n_m"][200:], pressure_pa=pressure[200:])
    warnings = [e for e in first.events + again.events if e.startswith(WARNING_PREFIX)]
    assert len(warnings) == 1, first.events + again.events
    assert "beyond the stroke 50 mm" in warnings[0] and "engine excitation" in warnings[0]
    one = DynamicsPipeline(SEED)
    seen = []
    for k in range(400):
        one.process_one(int(s["stamp_ns"][k]), float(s["theta_rad"][k]), float(s["torque_n_m"][k]), None, 40e5)
        seen += [e for e in one.last_events if e.startswith(WARNING_PREFIX)]
    assert len(seen) == 1 and "engine excitation" in seen[0]  # at the first sample already
    arr.set_params(SEED.replace(oil_temperature_c=80.0))  # a new parameter set is judged afresh
    res = arr.process(s["stamp_ns"] + 10**10, s["theta_rad"], s["torque_n_m"], pressure_pa=pressure)
    assert sum(e.startswith(WARNING_PREFIX) for e in res.events) == 1
    squeeze = DynamicsPipeline(pv.load_preset("moto_127cc"), "squeeze")
    res = squeeze.process(s["stamp_ns"], s["theta_rad"], s["torque_n_m"], pressure_pa=pressure)
    assert not [e for e in res.events if e.startswith(WARNING_PREFIX)]
