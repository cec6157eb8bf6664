"""The real-time film table against the direct solver, and its disk cache (docs/secondary.md section 6).

Acceptance of the design: on both presets the cycle traces and metrics of section 6 (e_t, e_b within 0.03 c RMS,
peak impact velocity and FMEP within 5 %, TKE within 10 %, min film within 10 %); per call, nodes are exact
and the interpolation error at random states is reported in docs/secondary.md (the 2 % per-call bound holds
for about 94 % of random states, not for all).
"""

from __future__ import annotations

import itertools
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest
from test_secondary_common import TABLE_DIR, lu_periodic, moto_periodic

from piston_vib_core.models.secondary import table_kernel
from piston_vib_core.models.secondary.film import DirectFilm
from piston_vib_core.models.secondary.presets import lu2018_params, moto_127cc_params
from piston_vib_core.models.secondary.table import (
    N_OUT,
    FilmTable,
    NodeStore,
    TableFilm,
    TableResolution,
    cache_path,
    default_cache_dir,
    read_cache,
    table_key,
    write_cache,
)
from piston_vib_core.models.secondary.table_kernel import _order

SMALL = TableResolution(8, 8, 6)


@pytest.mark.parametrize("preset", ["lu2018", "moto_127cc"])
@pytest.mark.slow
def test_cycle_acceptance_against_the_direct_solver(preset: str) -> None:
    run = lu_periodic if preset == "lu2018" else moto_periodic
    a, b = run("direct", slap_metric="traverse_peak"), run("table", slap_metric="traverse_peak")  # section 6.4's
    assert a.converged and b.converged
    c = (lu2018_params() if preset == "lu2018" else moto_127cc_params()).clearance_m
    for key in ("e_top_m", "e_bottom_m"):
        rms = float(np.sqrt(np.mean((a.samples[key] - b.samples[key]) ** 2)))
        assert rms < 0.03 * c, (key, rms / c)

    def peak(cy: dict) -> float:
        return max(ev["impact_velocity_m_per_s"] for ev in cy["slap_events"])

    assert peak(b.cycle) == pytest.approx(peak(a.cycle), rel=0.05)
    assert b.cycle["fmep_pa"] == pytest.approx(a.cycle["fmep_pa"], rel=0.05)
    assert b.cycle["transverse_kinetic_energy_j"] == pytest.approx(a.cycle["transverse_kinetic_energy_j"], rel=0.10)
    assert b.cycle["min_film_m"] == pytest.approx(a.cycle["min_film_m"], rel=0.10)


@pytest.mark.slow
def test_nodes_are_the_direct_solution_and_random_states_are_close() -> None:
    p = lu2018_params()
    direct = DirectFilm(p)
    table = FilmTable(p, TableResolution(), direct.grid, TABLE_DIR)
    c = p.clearance_m
    rng = np.random.default_rng(11)
    # a node: state (u, psi) on the grid, direction on the cube map (here the +U face centre)
    u, psi = table.store.u_nodes[30], table.store.psi_nodes[10]
    et, eb = table.coords.eps_of(np.array(u), np.array(psi))
    v = np.array([0.0, 0.0, 1.0]) / table.store._scale_u
    got = table.outputs(np.array([et * c]), np.array([eb * c]), v[:1], v[1:2], v[2:])
    ref = direct.stage1(float(et) * c, float(eb) * c, *v)
    assert got["F_film_N"][0] == pytest.approx(ref[0], rel=1e-9) and got["M_film_N_m"][0] == pytest.approx(
        ref[1], rel=1e-9
    )
    n = 150
    rho = rng.uniform(0.0, 0.97, n)
    ang = rng.uniform(-math.pi, math.pi, n)
    rb = table.coords.r_b(np.where(ang < 0, ang + math.pi, ang))
    et, eb = rho * rb * np.cos(ang) * c, rho * rb * np.sin(ang) * c
    vt, vb, uu = rng.uniform(-0.032, 0.032, n), rng.uniform(-0.032, 0.032, n), rng.uniform(-17.0, 17.0, n)
    out = table.outputs(et, eb, vt, vb, uu)
    ref = np.array([direct.stage1(et[k], eb[k], vt[k], vb[k], uu[k])[:2] for k in range(n)])
    err = np.abs(out["F_film_N"] - ref[:, 0]) / np.maximum(np.abs(ref[:, 0]), 0.01 * 12.7e3)
    assert np.median(err) < 0.005 and np.mean(err < 0.02) > 0.9
    scale = 0.01 * 12.7e3 * p.skirt_length_m / 2  # the moment: 1 % of the peak load at half the skirt
    err_m = np.abs(out["M_film_N_m"] - ref[:, 1]) / np.maximum(np.abs(ref[:, 1]), scale)
    assert np.median(err_m) < 0.01 and np.mean(err_m < 0.02) > 0.85


@pytest.mark.parametrize("preset", ["lu2018", "moto_127cc"])
def test_a_node_by_the_compiled_active_set_is_the_numpy_loops_node(preset: str, tmp_path: Path) -> None:
    """reynolds' nodes by reynolds_kernel.film_stage (compiled where numba is, else interpreted) against the
    numpy loop of NodeStore.compute, from the same start: the same values to rounding, the same solves."""
    p = (lu2018_params if preset == "lu2018" else moto_127cc_params)(film_solver="table")
    t = TableFilm(p, cache_dir=tmp_path, resolution=SMALL).table
    fast = NodeStore(p, SMALL, t.grid, t.coords, compiled=True)
    ref = NodeStore(p, SMALL, t.grid, t.coords, compiled=False)
    assert fast._fk is not None and ref._fk is None
    rng = np.random.default_rng(5)
    per = 6 * (SMALL.n_face + 1) ** 2
    nodes = [si * per + d for si in rng.choice(t.n_nodes // per, 4, replace=False).tolist()
             for d in rng.choice(per, 8, replace=False).tolist()]  # fmt: skip
    for node in nodes:
        a, b = np.array(fast.get(node)), np.array(ref.get(node))
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * np.abs(b).max(), err_msg=str(node))
    assert fast.solves == ref.solves and fast.new == ref.new == len(nodes)


def _random_states(c: float, seed: int, n: int) -> tuple[np.ndarray, ...]:
    """n random states (e_t, e_b [m], e_t', e_b' [m/s], U [m/s]) inside 0.8 c."""
    rng = np.random.default_rng(seed)
    et, eb = rng.uniform(-0.8, 0.8, n) * c, rng.uniform(-0.8, 0.8, n) * c
    return et, eb, rng.normal(0, 0.01, n), rng.normal(0, 0.01, n), rng.uniform(-10, 10, n)


def test_scalar_lookup_equals_the_vectorised_one_and_its_jacobians_are_the_interpolants() -> None:
    p = moto_127cc_params(film_solver="table")
    tf = TableFilm(p, cache_dir=TABLE_DIR, resolution=SMALL)
    n = 40
    et, eb, vt, vb, uu = _random_states(p.clearance_m, 5, n)
    vec = tf.table.outputs(et, eb, vt, vb, uu)
    sc = np.array([tf.stage1(et[k], eb[k], vt[k], vb[k], uu[k]) for k in range(n)])
    np.testing.assert_allclose(sc[:, 0], vec["F_film_N"], rtol=1e-10, atol=1e-9 * np.abs(vec["F_film_N"]).max())
    np.testing.assert_allclose(sc[:, 1], vec["M_film_N_m"], rtol=1e-10, atol=1e-9 * np.abs(vec["M_film_N_m"]).max())
    np.testing.assert_allclose(sc[:, 6], vec["F_friction_viscous_N"], rtol=1e-10)
    st = [et[3], eb[3], vt[3], vb[3], uu[3]]
    r = tf.stage1(*st)
    for i, (jf, d) in enumerate([(10, 1e-11), (11, 1e-11), (2, 1e-8), (3, 1e-8), (8, 1e-5)]):
        up, dn = list(st), list(st)
        up[i] += d
        dn[i] -= d
        assert (tf.stage1(*up)[0] - tf.stage1(*dn)[0]) / (2 * d) == pytest.approx(
            r[jf], rel=1e-4, abs=1e-6 * abs(r[jf])
        )


@pytest.mark.parametrize("compiled", [True, False])
def test_the_compiled_pad_loads_are_the_vectorised_lookups(compiled: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    """`TableFilm.pad_loads_and_floor` (table_kernel.table_pads, compiled and interpreted) against
    `FilmTable.outputs`, on states of both signs of psi (the mirror swaps the pads) and of every cube face."""
    if not compiled:
        monkeypatch.setattr(table_kernel, "table_pads", table_kernel.table_pads.py_func)
    p = moto_127cc_params(film_solver="table")
    tf = TableFilm(p, cache_dir=TABLE_DIR, resolution=SMALL)
    et, eb, vt, vb, uu = _random_states(p.clearance_m, 11, 60)
    uu[:10] *= 1e-4  # the velocity's largest component along e_t' or e_b': the other cube faces
    w_t, w_a, floor = tf.pad_loads_and_floor(et, eb, vt, vb, uu)
    ref = tf.table.outputs(et, eb, vt, vb, uu)
    assert np.any(np.arctan2(eb, et) < 0) and np.any(np.arctan2(eb, et) > 0)
    for got, key in ((w_t, "W_thrust_N"), (w_a, "W_anti_N"), (floor, "floor_share")):
        np.testing.assert_allclose(got, ref[key], rtol=1e-12, atol=1e-12 * np.abs(ref[key]).max(), err_msg=key)
    assert np.abs(w_t - w_a).max() > 1e-3 * np.abs(w_t).max()  # the pads differ: a swap would show


@pytest.mark.slow
def test_cache_is_keyed_reused_and_never_trusted_when_it_does_not_match(tmp_path: Path) -> None:
    p = moto_127cc_params(film_solver="table")
    state = (0.3e-5, -0.2e-5, 0.004, -0.001, 5.0)
    first = TableFilm(p, cache_dir=tmp_path, resolution=SMALL)
    ref = first.stage1(*state)
    assert first.cache_info["loaded_nodes"] == 0 and first.cache_info["unsaved_nodes"] > 0
    first.save()
    path = Path(first.cache_info["path"])
    assert path.is_file() and path.parent == tmp_path
    second = TableFilm(p, cache_dir=tmp_path, resolution=SMALL)
    assert second.cache_info["loaded_nodes"] > 0 and second.cache_info["rejected"] is None
    assert second.stage1(*state) == ref and second.cache_info["unsaved_nodes"] == 0
    # anything the film depends on gives another file
    other = moto_127cc_params(film_solver="table", clearance_m=23e-6)
    assert cache_path(other, SMALL, tmp_path) != path
    assert table_key(other, SMALL) != table_key(p, SMALL)
    # a file whose stored key does not match is ignored and replaced
    with np.load(path) as z:
        data = {k: z[k] for k in z.files}
    key = json.loads(str(data["key"]))
    key["clearance_m"] = 1.0
    np.savez(path, **{**data, "key": json.dumps(key, sort_keys=True)})
    third = TableFilm(p, cache_dir=tmp_path, resolution=SMALL)
    assert third.cache_info["rejected"] == "key mismatch" and third.cache_info["loaded_nodes"] == 0
    assert third.stage1(*state) == ref
    third.save()
    assert TableFilm(p, cache_dir=tmp_path, resolution=SMALL).cache_info["rejected"] is None
    # a damaged file is rebuilt, not trusted
    path.write_bytes(b"not a table")
    fourth = TableFilm(p, cache_dir=tmp_path, resolution=SMALL)
    assert fourth.cache_info["rejected"].startswith("unreadable") and fourth.stage1(*state) == ref


def test_a_save_merges_its_fresh_nodes_into_the_file_and_rewrites_a_file_that_does_not_read_back(
    tmp_path: Path,
) -> None:
    key = table_key(moto_127cc_params(film_solver="table"), SMALL)
    path = tmp_path / "t.npz"

    def vals(*nodes: int) -> dict[int, tuple[float, ...]]:
        return {k: tuple(float(k + j) for j in range(N_OUT)) for k in nodes}

    def on_file() -> dict[int, tuple[float, ...]]:
        got, reason = read_cache(path, key, 1000)
        assert reason is None
        return got

    write_cache(path, key, vals(1, 2, 3), 1000)
    assert on_file() == vals(1, 2, 3)
    write_cache(path, key, vals(1, 2, 3, 4), 1000, [4])  # this process computed 4
    write_cache(path, key, vals(1, 2, 3, 10), 1000, [10])  # another one, which loaded 1-3, computed 10
    assert on_file() == vals(1, 2, 3, 4, 10)
    # only the fresh nodes are taken from `values`: the file's own are kept as they are
    write_cache(path, key, {**vals(1, 2, 3, 11), 1: (9.0,) * N_OUT}, 1000, [11])
    assert on_file() == vals(1, 2, 3, 4, 10, 11)
    for damage in (b"not a table", None):  # damaged, then deleted: the writer's every value is written
        if damage is None:
            path.unlink()
        else:
            path.write_bytes(damage)
        write_cache(path, key, vals(1, 2, 12), 1000, [12])
        assert on_file() == vals(1, 2, 12)


def test_read_only_cache_and_default_directory(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_cache_dir() == tmp_path / "xdg" / "piston_vib"
    ro = tmp_path / "ro"
    ro.mkdir()
    os.chmod(ro, 0o500)
    try:
        tf = TableFilm(moto_127cc_params(film_solver="table"), cache_dir=ro / "sub", resolution=SMALL)
        r = tf.stage1(0.0, 0.0, 0.001, 0.0, 3.0)
        tf.save()
        if os.geteuid() != 0:  # root writes anyway
            assert tf.cache_info["write_error"] is not None
        assert all(math.isfinite(x) for x in r)
    finally:
        os.chmod(ro, 0o700)


def test_the_kuhn_walk_order_is_the_fractions_sorted_descending_ties_to_the_higher_dimension() -> None:
    """Every pattern of ties among four fractions, compiled and interpreted."""
    for q in itertools.product((0.0, 0.25, 0.5, 1.0), repeat=4):
        want = tuple(sorted(range(4), key=lambda d: (-q[d], -d)))
        assert _order(*q) == want and _order.py_func(*q) == want, q
