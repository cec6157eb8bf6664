"""The elastic skirt (docs/secondary.md, section 4.4): against an independent solve, its stiff limit, the
FE file's resampling, its refusals, and the Jacobians the integrator takes from it."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_bvp
from test_secondary_common import FD_STATE, assert_jacobians_match_finite_differences, geometry_g

from piston_vib_core.models.secondary.compliance_file import write_compliance_csv
from piston_vib_core.models.secondary.elastic import mirrored_vt_rad, winkler_compliance_m_per_pa
from piston_vib_core.models.secondary.film import DirectFilm, FilmIntegrals
from piston_vib_core.models.secondary.presets import lu2018_params
from piston_vib_core.models.secondary.reynolds import ReynoldsSolver
from piston_vib_core.params import ParameterError

C = 50e-6  # lu2018's clearance
# Both ends towards the thrust side and approaching it: every interior node of the thrust pad is loaded.
STATE = (0.5 * C, 0.3 * C, 0.02, 0.01)


def solved(u: float, **kw: object) -> tuple[ReynoldsSolver, np.ndarray]:
    s = ReynoldsSolver(lu2018_params(**kw))  # type: ignore[arg-type]
    sol = s.solve(*STATE, u, basis=False, warm=False)
    assert sol.converged
    return s, sol.pressure_pa


@pytest.mark.parametrize("u", [0.0, 1.0, -1.0])
def test_winkler_film_matches_an_independent_solve_line_by_line(u: float) -> None:
    """Axial flow only: each line of constant vt is the two-point problem
    (h^3 p')' = 6 mu U h' + 12 mu dh_rigid/dt, h = h_rigid + C p, p = 0 at both edges, which scipy's
    collocation solver (solve_bvp) solves on its own mesh; the finite volumes agree to their second-order error."""
    kw = {"skirt_compliance": "winkler", "film_flow": "axial_only", "grid_axial": 81, "grid_circumferential": 9}
    s, p = solved(u, **kw)
    _, p_rigid = solved(u, **{**kw, "skirt_compliance": "none"})
    params, g, geom = s.params, s.grid, s.geom
    cw, mu, ls = winkler_compliance_m_per_pa(params), params.viscosity, params.skirt_length_m
    e_t, e_b, v_t, v_b = STATE
    thrust_lines = np.unique(g.vt[g.block == 0])[:-1]  # the pad's arc edge is a boundary line (p = 0)
    compared = 0
    for vt in thrust_lines:
        on = np.isclose(g.vt, vt) & (g.block == 0)
        z, p_fv = g.z[on], p[on]
        assert np.all(p_fv[1:-1] > 0.0)  # nothing cavitated: the two-point problem is the same problem

        def rhs(zz: np.ndarray, y: np.ndarray, vt: float = vt) -> np.ndarray:
            h = geom.film_m(vt, zz, e_t, e_b) + cw * y[0]
            dhdt = -(v_t * (1 - zz / ls) + v_b * zz / ls) * math.cos(vt)
            return np.vstack([(y[1] + 6 * mu * u * h) / h**3, 12 * mu * dhdt])

        mesh = np.linspace(0.0, ls, 401)
        bvp = solve_bvp(rhs, lambda a, b: np.array([a[0], b[0]]), mesh, np.zeros((2, mesh.size)), tol=1e-7,
                        max_nodes=400_000)  # fmt: skip
        if bvp.status != 0:
            continue
        compared += 1
        p_ref = bvp.sol(z)[0]
        assert np.abs(p_fv - p_ref).max() <= 5e-4 * np.abs(p_ref).max()
    assert compared >= 3
    # the skirt gives way: the peak is far below the rigid skirt's (14 um per MPa on lu2018)
    assert p.max() < 0.5 * p_rigid.max()


@pytest.mark.parametrize("cav", ["reynolds", "none"])
def test_a_stiffer_skirt_tends_to_the_rigid_film_in_proportion_to_its_compliance(cav: str) -> None:
    kw = {"cavitation_model": cav}
    _, p_rigid = solved(4.0, **kw)
    diffs = []
    for t in (0.05, 0.1):  # the wall thickness: the compliance R^2 / (E t) halves (6 and 3 nm/MPa)
        _, p = solved(4.0, skirt_compliance="winkler", skirt_modulus_pa=1e13, skirt_wall_thickness_m=t, **kw)
        diffs.append(np.abs(p - p_rigid).max() / p_rigid.max())
    assert 0.0 < diffs[1] < diffs[0] < 5e-3
    assert diffs[0] / diffs[1] == pytest.approx(2.0, rel=0.05)


def _winkler_as_an_fe_file(path: Path, params: object) -> None:
    """The winkler skirt written as an FE tool would: every grid node and its mirror image, each with the
    compliance c / A (A its whole area on the skirt, both halves for a node on a pad's centre line)."""
    g = ReynoldsSolver(params).grid  # type: ignore[arg-type]
    c = winkler_compliance_m_per_pa(params)  # type: ignore[arg-type]
    mirror = mirrored_vt_rad(g.vt)
    own_line = np.isclose(np.cos(g.vt - mirror), 1.0)  # vt = 0 or pi: its own mirror image
    vt = np.concatenate([g.vt, mirror[~own_line]])
    z = np.concatenate([g.z, g.z[~own_line]])
    area = np.concatenate([np.where(own_line, 2.0 * g.area, g.area), g.area[~own_line]])
    write_compliance_csv(str(path), vt, z, np.diag(c / area))


def test_a_file_holding_the_winkler_skirt_on_the_grid_gives_the_winkler_film(tmp_path: Path) -> None:
    base = lu2018_params(cavitation_model="reynolds", skirt_compliance="winkler")
    path = tmp_path / "winkler.csv"
    _winkler_as_an_fe_file(path, base)
    from_file = base.replace(skirt_compliance="file", skirt_compliance_file=str(path))
    s_w, s_f = ReynoldsSolver(base), ReynoldsSolver(from_file)
    assert s_f.compliance is not None and s_f.compliance.matrix is not None
    assert np.allclose(s_f.compliance.matrix, np.diag(s_w.compliance.diagonal), rtol=0, atol=1e-12 * C)  # type: ignore[union-attr, arg-type]
    a = s_w.solve(*STATE, 3.0, basis=False, warm=False)
    b = s_f.solve(*STATE, 3.0, basis=False, warm=False)
    assert np.abs(a.pressure_pa - b.pressure_pa).max() <= 1e-9 * a.pressure_pa.max()


def test_a_coarser_fe_mesh_is_resampled_onto_the_film_grid(tmp_path: Path) -> None:
    """An FE mesh of its own (13 x 9 nodes per pad) holding a smooth symmetric kernel: the film sees it
    interpolated, and a uniform pressure's deflection follows the kernel's row sums."""
    params = lu2018_params(cavitation_model="reynolds")
    arc, ls = params.skirt_arc_rad, params.skirt_length_m
    vt1, z1 = np.meshgrid(np.linspace(-arc, arc, 13), np.linspace(0.0, ls, 9))
    vt = np.concatenate([vt1.ravel(), math.pi + vt1.ravel()])
    z = np.concatenate([z1.ravel(), z1.ravel()])
    x = np.column_stack([params.piston_radius_m * vt, z])
    d2 = ((x[:, None, :] - x[None, :, :]) ** 2).sum(-1)
    kernel = 1e-9 * np.exp(-d2 / (0.01**2))  # [m/N]: positive definite (a Gaussian kernel)
    path = tmp_path / "fe.csv"
    write_compliance_csv(str(path), vt, z, kernel)
    s = ReynoldsSolver(params.replace(skirt_compliance="file", skirt_compliance_file=str(path)))
    assert s.compliance is not None and s.compliance.matrix is not None
    c = s.compliance.matrix
    assert np.all(np.isfinite(c)) and np.all(np.diag(c) > 0.0)
    sol = s.solve(*STATE, 2.0, basis=False, warm=False)
    assert sol.converged and sol.deflection_m is not None
    assert np.allclose(sol.deflection_m, c @ sol.pressure_pa)
    # the two pads are far apart: a load on the thrust pad does not move the anti-thrust pad
    g = s.grid
    assert np.abs(c[np.ix_(g.block == 1, g.block == 0)]).max() < 1e-12 * np.abs(c).max()


def _expect_refusal(path: Path, text: str, match: str) -> None:
    path.write_text(text)
    with pytest.raises(ParameterError) as info:
        lu2018_params(skirt_compliance="file", skirt_compliance_file=str(path))
    assert info.value.key == "skirt_compliance_file"
    assert match in str(info.value), str(info.value)


def test_bad_compliance_files_are_refused_naming_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(ParameterError) as info:
        lu2018_params(skirt_compliance="file", skirt_compliance_file=str(tmp_path / "missing.csv"))
    assert info.value.key == "skirt_compliance_file" and "cannot be read" in str(info.value)
    with pytest.raises(ParameterError, match="needed when skirt_compliance is file"):
        lu2018_params(skirt_compliance="file")
    ok_rows = ["0,0,1e-9,0,0", "0.1,0,0,1e-9,0", "0,0.01,0,0,1e-9"]
    _expect_refusal(tmp_path / "a.csv", "vt_rad,z_m,c1,c2,c3\n" + "\n".join(ok_rows[:2]) + "\n0,x,0,0,1\n", "line 4")
    _expect_refusal(tmp_path / "b.csv", "\n".join(ok_rows[:2]) + "\n0,0.01,0,0\n", "has 4 values")
    _expect_refusal(tmp_path / "c.csv", "\n".join(r + ",0" for r in ok_rows) + "\n", "each row needs")
    _expect_refusal(tmp_path / "d.csv", "0,0,1e-9,1e-10,0\n0.1,0,0,1e-9,0\n0,0.01,0,0,1e-9\n", "not symmetric")
    _expect_refusal(tmp_path / "e.csv", "0,0,1e-9,0,0\n0.1,0,0,-1e-9,0\n0,0.01,0,0,1e-9\n", "diagonal entry")
    _expect_refusal(tmp_path / "f.csv", "0,0,1e-9,2e-9,0\n0.1,0,2e-9,1e-9,0\n0,0.01,0,0,1e-9\n", "semi-definite")
    _expect_refusal(tmp_path / "g.csv", "0,0,1e-9,0,0\n0.1,0,0,nan,0\n0,0.01,0,0,1e-9\n", "not finite")
    _expect_refusal(tmp_path / "h.csv", "0,0,1e-9,0,0\n0,0,0,1e-9,0\n0,0.01,0,0,1e-9\n", "twice")
    _expect_refusal(tmp_path / "i.csv", "0,0\n", "at least 3")
    # a valid file on a small patch of the thrust pad does not cover the film grid
    (tmp_path / "j.csv").write_text("\n".join(ok_rows) + "\n")
    params = lu2018_params(skirt_compliance="file", skirt_compliance_file=str(tmp_path / "j.csv"))
    with pytest.raises(ParameterError, match=r"does not cover the film grid: \d+ grid points of the thrust pad"):
        ReynoldsSolver(params)


def test_the_elastic_skirt_refuses_what_it_cannot_be_solved_with() -> None:
    for changes, key in (
        ({"film_solver": "table"}, "film_solver"),
        ({"cavitation_model": "gumbel"}, "cavitation_model"),
        ({"cavitation_model": "jfo"}, "cavitation_model"),
    ):
        with pytest.raises(ParameterError) as info:
            lu2018_params(skirt_compliance="winkler", **changes)
        assert info.value.key == key


def test_elastic_film_jacobians_match_finite_differences() -> None:
    """The adjoint J^-T w of the coupled film gives the integrator exact derivatives, as the rigid one's K^-1 w."""
    f = DirectFilm(geometry_g(cavitation_model="reynolds", skirt_profile="barrel", skirt_arc_rad=1.047,
                              skirt_compliance="winkler"))  # fmt: skip
    r = assert_jacobians_match_finite_differences(f)
    assert f.failures == {"active_set_not_converged": 0, "linalg_error": 0, "non_finite": 0}
    again = f.stage1(*FD_STATE)  # warm-started from another state: the same solution
    assert again[:2] == pytest.approx(r[:2], rel=1e-9)
    assert r[0] == pytest.approx(float(f._sol1.pressure_pa @ FilmIntegrals(f.grid).w_force), rel=1e-12)  # type: ignore[union-attr]
