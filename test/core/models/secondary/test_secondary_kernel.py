"""The secondary model's compiled kernels against the same kernels interpreted (piston_vib_core/_jit.py).

The interpreted run is a real subprocess with PISTON_VIB_NO_JIT=1 (every kernel then runs as plain Python,
the path of a host without numba); it must say so once on stderr and give the compiled run's results.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from piston_vib_core import _jit

pytestmark = pytest.mark.slow

# A short case through `SecondaryStream.process` and `step()`: both film solvers, from rest at -360 deg over
# the firing TDC on 2 deg samples (the table's run on to 400 deg: one cycle block), every output written
# out; a rougher skirt (sigma 3 um: contact below 12 um of film) so that the contact kernel is in it.
CASE = r"""
import json, math, sys
import numpy as np
from piston_vib_core.models.secondary.presets import moto_127cc_params, moto_127cc_pressure_model
from piston_vib_core.models.secondary.stream import SecondaryStream


omega = 3000 * 2 * math.pi / 60
th = math.radians(-360.0) + np.radians(2.0) * np.arange(int(sys.argv[2]))
t = (th - th[0]) / omega
p = moto_127cc_pressure_model().pressure_pa(th)
out = {}
for solver, n in (("table", th.size), ("direct", 12)):
    st = SecondaryStream(moto_127cc_params(film_solver=solver, surface_roughness_m=3e-6), cache_dir=sys.argv[3])
    res = st.process(t[:n], th[:n], np.zeros(n), np.full(n, omega), p[:n])
    for key, val in res.extra.items():
        out[f"{solver}/{key}"] = np.asarray(val, dtype=float).tolist()
    # the crossings and slap events of the cycle block (the crossing kernel, on the film-views kernel's films)
    for block in st.pop_cycle_summaries():
        out[f"{solver}/crossings"] = [[x["crank_deg"], x["end_t_s"], x["peak_velocity_m_per_s"],
                                       x["approach_dissipation_j"], float(x["impact"])] for x in block["crossings"]]
        out[f"{solver}/events"] = [[e["crank_deg"], e["impact_velocity_m_per_s"], e["kinetic_energy_j"]]
                                   for e in block["slap_events"]]
    st.save_film_table()
live = SecondaryStream(moto_127cc_params(film_solver="table", surface_roughness_m=3e-6), cache_dir=sys.argv[3])
rows = [live.step(float(t[i]), float(th[i]), 0.0, omega, float(p[i])) for i in range(0, th.size, 9)]
out["step"] = [list(map(float, r)) for r in rows]
json.dump(out, open(sys.argv[1], "w"))
"""


def _run(tmp_path: Path, name: str, n: int, no_jit: bool) -> tuple[dict[str, list[float]], str]:
    out = tmp_path / f"{name}.json"
    env = dict(os.environ)
    env.pop(_jit.NO_JIT_ENV, None)
    if no_jit:
        env[_jit.NO_JIT_ENV] = "1"
    proc = subprocess.run(
        [sys.executable, "-c", CASE, str(out), str(n), str(tmp_path / "table")],
        env=env,
        capture_output=True,
        text=True,
        timeout=900,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(out.read_text()), proc.stderr


@pytest.mark.skipif(not _jit.COMPILED, reason="numba is not installed: nothing compiled to compare with")
def test_compiled_and_interpreted_kernels_agree(tmp_path: Path) -> None:
    compiled, err_c = _run(tmp_path, "compiled", 381, no_jit=False)
    interpreted, err_i = _run(tmp_path, "interpreted", 381, no_jit=True)
    said = [line for line in err_i.splitlines() if "run interpreted" in line]
    assert len(said) == 1 and _jit.NO_JIT_ENV in said[0]  # once, and why
    assert "run interpreted" not in err_c
    assert compiled.keys() == interpreted.keys()
    for key, a in compiled.items():
        x, y = np.asarray(a, dtype=float), np.asarray(interpreted[key], dtype=float)
        assert x.shape == y.shape, key
        scale = float(np.max(np.abs(x), initial=0.0)) or 1.0
        assert np.all(np.abs(x - y) <= 1e-9 * scale), (key, float(np.max(np.abs(x - y))) / scale)
    # the case moved the piston and touched the liner: the comparison covers the contact kernel too
    assert np.max(np.abs(compiled["table/e_top_m"])) > 0.0
    assert np.max(compiled["table/p_contact_max_Pa"]) > 0.0
    assert len(compiled["table/crossings"]) >= 2 and len(compiled["table/events"]) >= 1  # the slap kernels too
