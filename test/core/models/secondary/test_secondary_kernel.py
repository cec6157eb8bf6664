"""The secondary model's compiled kernels against the same kernels interpreted (piston_vib_core/_jit.py).

The interpreted run is a real subprocess with PISTON_VIB_NO_JIT=1 (every kernel then runs as plain Python,
the path of a host without numba); it must say so once on stderr and give the compiled run's results.
"""

from __future__ import annotations

import json
import os
import shutil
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


def test_kernel_cache_goes_to_the_user_cache_dir(tmp_path: Path) -> None:
    """numba's cache under $XDG_CACHE_HOME/piston_vib/numba-<version>-<source digest>, not in the (maybe
    read-only) tree."""
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", _jit.NO_JIT_ENV)}
    env["XDG_CACHE_HOME"] = str(tmp_path)
    code = "from piston_vib_core import _jit; import os; print(_jit.COMPILED, os.environ.get('NUMBA_CACHE_DIR'))"
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    compiled, folder = proc.stdout.split()
    if compiled == "True":
        assert Path(folder).parent == tmp_path / "piston_vib"
        assert Path(folder).name.startswith("numba-") and Path(folder).name.endswith(_jit.source_digest())
    assert "compiled" not in proc.stderr  # importing compiles nothing


@pytest.mark.skipif(not _jit.COMPILED, reason="numba is not installed: nothing is cached")
def test_a_changed_callee_in_another_file_is_compiled_anew_not_loaded_stale(tmp_path: Path) -> None:
    """numba checks a cached kernel against its own file only: a caller whose callee (in another file)
    changed would load its old machine code, the old callee inside. The cache is keyed by the sources'
    digest, so the caller sees the new callee. A copy of the core with two probe modules, run twice in fresh
    processes on one cache."""
    root = tmp_path / "src"
    shutil.copytree(Path(_jit.__file__).parent, root / "piston_vib_core", ignore=shutil.ignore_patterns("__pycache__"))
    probe_b = root / "piston_vib_core" / "_probe_b.py"
    kernel_of = "from piston_vib_core._jit import kernel\n\n\n@kernel\n"
    probe_b.write_text(kernel_of + "def callee(x):\n    return x + 1.0\n")
    (root / "piston_vib_core" / "_probe_a.py").write_text(
        "from piston_vib_core._probe_b import callee\n" + kernel_of + "def caller(x):\n    return 2.0 * callee(x)\n"
    )
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", _jit.NO_JIT_ENV)}
    env["XDG_CACHE_HOME"] = str(tmp_path / "cache")
    code = f"import sys; sys.path.insert(0, {str(root)!r}); from piston_vib_core._probe_a import caller; "
    code += "print(caller(1.0))"

    def run() -> float:
        proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
        return float(proc.stdout)

    assert run() == 4.0
    assert run() == 4.0  # from the cache now
    probe_b.write_text(kernel_of + "def callee(x):\n    return x + 2.0\n")  # the same size: numba's stamp
    assert run() == 6.0
    assert len(list((tmp_path / "cache" / "piston_vib").iterdir())) == 2  # the first cache stays beside it
