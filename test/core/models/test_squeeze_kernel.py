"""The squeeze model's compiled step loop (piston_vib_core/models/squeeze_kernel.py) against itself interpreted.

The interpreted run is a real subprocess with PISTON_VIB_NO_JIT=1 (the path of a host without numba); it must
give the compiled run's motion and slap events. The block loop that empties the event rows is checked in
process with an event buffer too small for one call.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from piston_vib_core import _jit
from piston_vib_core.models import squeeze_kernel as sk
from piston_vib_core.models.squeeze import SqueezeStream
from piston_vib_core.params_files import load_preset

# A fast crossing on thin oil (slaps on both sides every revolution), with shear thinning so the
# viscosity-scale path runs too; one call for the whole run, and the same run in uneven chunks.
CASE = r"""
import json, math, sys
import numpy as np
from piston_vib_core.models.squeeze import SqueezeStream
from piston_vib_core.params_files import load_preset

params = load_preset("moto_127cc").replace(
    viscosity_pa_s=1e-4, side_force_model="lumped", contact_damping_n_s_per_m=50.0
)
w = 2 * math.pi * 50
t = np.arange(int(sys.argv[2])) * 2.5e-5
theta = np.mod(w * t, 2 * math.pi)
fn = 2e5 * np.sin(w * t)
out = {}
lat = SqueezeStream(params).lateral
x, v = lat.process(t, fn, theta, 1.0 + 0.2 * np.sin(3 * w * t))
out["x"], out["v"] = x.tolist(), v.tolist()
out["events"] = [
    [e.t_s, e.crank_angle_rad, e.impact_speed_m_per_s, 1.0 if e.side == "thrust" else -1.0] for e in lat.events
]
json.dump(out, open(sys.argv[1], "w"))
"""


def _run(tmp_path: Path, name: str, n: int, no_jit: bool) -> tuple[dict[str, list], str]:  # type: ignore[type-arg]
    out = tmp_path / f"{name}.json"
    env = dict(os.environ)
    env.pop(_jit.NO_JIT_ENV, None)
    if no_jit:
        env[_jit.NO_JIT_ENV] = "1"
    proc = subprocess.run(
        [sys.executable, "-c", CASE, str(out), str(n)], env=env, capture_output=True, text=True, timeout=900,
        check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(out.read_text()), proc.stderr


@pytest.mark.slow
@pytest.mark.skipif(not _jit.COMPILED, reason="numba is not installed: nothing compiled to compare with")
def test_compiled_and_interpreted_squeeze_kernels_agree(tmp_path: Path) -> None:
    compiled, err_c = _run(tmp_path, "compiled", 4000, no_jit=False)
    interpreted, err_i = _run(tmp_path, "interpreted", 4000, no_jit=True)
    assert sum("run interpreted" in line for line in err_i.splitlines()) == 1
    assert "run interpreted" not in err_c
    assert len(compiled["events"]) >= 3  # both sides reached: the contact and event paths ran
    for key in ("x", "v", "events"):
        a, b = np.asarray(compiled[key], dtype=float), np.asarray(interpreted[key], dtype=float)
        assert a.shape == b.shape, key
        scale = float(np.max(np.abs(a)))
        assert np.all(np.abs(a - b) <= 1e-12 * scale), (key, float(np.max(np.abs(a - b))) / scale)


def test_a_full_event_buffer_resumes_where_it_stopped() -> None:
    params = load_preset("moto_127cc").replace(viscosity_pa_s=1e-4, side_force_model="lumped")
    w = 2 * math.pi * 50
    t = np.arange(6000) * 2.5e-5
    theta, fn = np.mod(w * t, 2 * math.pi), 2e5 * np.sin(w * t)
    whole = SqueezeStream(params).lateral
    x_ref, v_ref = whole.process(t, fn, theta)
    small = SqueezeStream(params).lateral
    small._events = np.empty((sk.EVENTS_PER_INTERVAL_MAX + 1, 4))  # room for one interval's worth, then resume
    x, v = small.process(t, fn, theta)
    assert len(whole.events) >= 4
    assert small.events == whole.events
    assert np.array_equal(x, x_ref) and np.array_equal(v, v_ref)


def test_helpers_are_the_film_table_and_the_wall() -> None:
    tab = np.array([1.0, 2.0, 4.0])
    clr, inv_ds, e_cap = 1e-5, 2.0, 0.9
    fac, dfx = sk.film_factor(tab, 0.0, inv_ds, clr, e_cap)
    assert (fac, dfx) == (1.0, 1.0 * inv_ds / clr)
    ax = clr * (1.0 - math.exp(-0.25))  # s = 0.25: u = 0.5, halfway between nodes 0 and 1
    fac, _ = sk.film_factor(tab, ax, inv_ds, clr, e_cap)
    assert fac == pytest.approx(1.5, rel=1e-12)
    assert sk.film_factor(tab, clr, inv_ds, clr, e_cap) == (4.0, 0.0)  # held beyond e_cap
    assert sk.contact_force(0.5 * clr, 1.0, clr, 1e8, 10.0) == 0.0
    assert sk.contact_force(2 * clr, 0.0, clr, 1e8, 10.0) == pytest.approx(1e8 * clr)
    assert sk.contact_force(-2 * clr, 0.0, clr, 1e8, 10.0) == pytest.approx(-1e8 * clr)
    assert sk.contact_force(1.01 * clr, -1e6, clr, 1e8, 10.0) == 0.0  # pulls never


def test_warm_up_leaves_the_stream_as_new() -> None:
    params = load_preset("moto_127cc")
    t = np.arange(200) * 1e-4
    theta, torque = np.mod(314.0 * t, 2 * math.pi), 20.0 * np.sin(314.0 * t)
    fresh = SqueezeStream(params).process(t, theta, torque)
    warmed = SqueezeStream(params)
    warmed.warm_up()
    assert warmed.last_time_s is None and warmed.events == []
    again = warmed.process(t, theta, torque)
    assert np.array_equal(again.x_m, fresh.x_m) and np.array_equal(again.vx_m_per_s, fresh.vx_m_per_s)
