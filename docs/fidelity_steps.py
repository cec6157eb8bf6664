"""How much each modelling choice moves the headline figures, one choice at a time (README, docs/models.md).

Each simpler choice a model could make instead is set with the same code (a parameter or a small
override), so every choice's effect is shown on its own:
- the squeeze model on moto_127cc at 3000 rpm full load: (A) all the simpler choices, the third
  cycle from rest (rod inertia of a uniform bar, 0.2 kg axial piston mass without rings,
  combustion 50 % burned at TDC from BDC with one exponent 1.3 and 225 J); then, cumulatively,
  (B) the periodic steady state, (C) the two-mass rod inertia, (D) one mass bookkeeping (the
  0.33 kg assembly axially too), (E) the default combustion, i.e. every default;
- the source's step case (seed_127cc): the step sampled (linear between samples) against the exact one;
- the bench's torque fed alone: the side force it gives against the pressure-driven one;
- the combustion figures of the default bench case: peak pressure, its angle, IMEP;
- thermal clearance and shear thinning switched on (both are off by default).

    .venv/bin/python docs/fidelity_steps.py
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np

import piston_vib_core as pv
from piston_vib_core.cyclic import CycleExcitation, lateral_change_ratio, run_to_steady_state
from piston_vib_core.engine.cylinder_pressure import CylinderPressureModel, CylinderPressureParams
from piston_vib_core.engine.excitation import CrankMotion, EngineExcitation
from piston_vib_core.engine.kinematics import pin_force_n, torque_from_pin_force_n_m
from piston_vib_core.engine.piston_forces import CrankTrainModel, forces_from_pressure, forces_from_torque
from piston_vib_core.models.seed import seed_coefficients, step_samples
from piston_vib_core.models.squeeze import SqueezeStream
from piston_vib_core.stream import make_stream

MOTO = pv.load_preset("moto_127cc")
SAMPLES = 2000
SIMPLE_COMBUSTION = CylinderPressureParams(
    compression_exponent=1.3,
    expansion_exponent=1.3,
    intake_close_deg=-180.0,
    burn_start_deg=-26.0,
    heat_release_j=225.0,
)
UNIFORM_BAR = MOTO.rod_mass_kg * MOTO.rod_length_m**2 / 12.0


def squeeze_case(
    params: pv.PistonParams, cylinder: CylinderPressureParams, axial_mass_kg: float | None
) -> tuple[Callable[[], SqueezeStream], CycleExcitation]:
    """A stream factory (with the axial piston mass overridden, the old bookkeeping) and one cycle."""
    engine = EngineExcitation(params, CrankMotion(3000.0), cylinder)
    e = engine.cycle(SAMPLES)

    def make() -> SqueezeStream:
        stream = SqueezeStream(params)
        if axial_mass_kg is not None:
            stream.crank = dataclasses.replace(stream.crank, piston_mass_kg=axial_mass_kg)
        return stream

    cycle = CycleExcitation.from_arrays(
        e.t_s, e.theta_rad, e.torque_n_m, engine.cycle_s, 4 * math.pi, e.omega_rad_s, e.pressure_pa
    )
    return make, cycle


def figures(out: pv.StreamOutput, theta: np.ndarray) -> str:
    x = out.x_m * 1e6
    fn = out.extra["side_force_n"]
    i = int(np.argmax(np.abs(fn)))
    c = out.extra["film_damping_n_s_per_m"]
    deg = math.degrees(float(np.mod(theta[i], 4 * math.pi)))
    return (
        f"{np.abs(x).max():.3f} | {x.min():.3f} .. {x.max():.3f} | {abs(fn[i]):.1f} at {deg:.0f} deg "
        f"| {c.min():.3g} .. {c.max():.3g}"
    )


def squeeze_steps() -> None:
    print("squeeze on moto_127cc, 3000 rpm full load (cumulative choices):")
    print("| step | cycles | peak abs(x) [um] | x range [um] | peak abs(FN) [N] | C(e) [N s/m] |")
    print("|---|---|---|---|---|---|")
    old = MOTO.replace(rod_inertia_cg_kg_m2=UNIFORM_BAR)
    steps = [
        (
            "A third cycle from rest, uniform-bar rod, 0.2 kg axially, burn centred at TDC",
            old,
            SIMPLE_COMBUSTION,
            0.2,
            False,
        ),
        ("B + periodic steady state", old, SIMPLE_COMBUSTION, 0.2, True),
        ("C + two-mass rod inertia (1.89e-3 instead of 6.56e-4 kg m^2)", MOTO, SIMPLE_COMBUSTION, 0.2, True),
        ("D + one mass bookkeeping (0.33 kg axially)", MOTO, SIMPLE_COMBUSTION, None, True),
        ("E + MBT burn, IVC, n_c/n_e, 280 J (the defaults)", MOTO, CylinderPressureParams(), None, True),
    ]
    for name, params, cylinder, axial, periodic in steps:
        make, cycle = squeeze_case(params, cylinder, axial)
        if periodic:
            run = run_to_steady_state(
                make, cycle, lateral_change_ratio(params.clearance_m), params.periodic_tol_ratio, params.max_cycles
            )
            out, cycles = run.output, f"{run.report.cycles} (change {run.report.change:.1e} c)"
        else:
            stream = make()
            inputs = [cycle.cycle(k) for k in range(3)]
            out = stream.process(
                np.concatenate([i.t_s for i in inputs]),
                np.concatenate([i.theta_rad for i in inputs]),
                np.concatenate([i.torque_n_m for i in inputs]),
                np.concatenate([i.omega_rad_s for i in inputs]),  # type: ignore[misc]
                np.concatenate([i.pressure_pa for i in inputs]),  # type: ignore[misc]
            )
            out = pv.StreamOutput(
                out.t_s[-SAMPLES:], out.fx_n[-SAMPLES:], out.fy_n[-SAMPLES:], out.x_m[-SAMPLES:],
                out.y_m[-SAMPLES:], out.vx_m_per_s[-SAMPLES:], out.vy_m_per_s[-SAMPLES:],
                {k: v[-SAMPLES:] for k, v in out.extra.items()},
            )  # fmt: skip
            cycles = "3 from rest"
        print(f"| {name} | {cycles} | {figures(out, cycle.inputs.theta_rad)} |")
    print()


def step_case() -> None:
    src = pv.load_preset("seed_127cc")
    new = pv.solve(src, method="exact")
    # The step sampled: linear between samples, the period closed towards the first sample.
    s = step_samples(src, SAMPLES)
    c = seed_coefficients(src)
    x_old, _ = pv.periodic_steady_state(c.system_x, s["t_s"], s["fx_n"], src.step_period_s, hold="foh")
    y_old, _ = pv.periodic_steady_state(c.system_y, s["t_s"], s["fy_n"], src.step_period_s, hold="foh")
    x_old, y_old = x_old[s["grid"]], y_old[s["grid"]]
    print("the source's step case (seed_127cc), exact periodic state:")
    print("| method | x mean [m] | x swing [um] | y mean [mm] | y swing [mm] | mean off, % of swing (x / y) |")
    print("|---|---|---|---|---|---|")
    for name, x, y in (("sampled, ramped at t = 0", x_old, y_old), ("exact step", new.x_m, new.y_m)):
        off_x = (x.mean() - new.x_m.mean()) / np.ptp(new.x_m) * 100
        off_y = (y.mean() - new.y_m.mean()) / np.ptp(new.y_m) * 100
        print(
            f"| {name} | {x.mean():.7g} | {np.ptp(x) * 1e6:.4g} | {y.mean() * 1e3:.5g} | {np.ptp(y) * 1e3:.4g} "
            f"| {off_x:.2g} / {off_y:.2g} |"
        )
    print()


def bench_torque() -> None:
    print("torque fed alone vs pressure: max |FN_torque - FN_pressure| over a cycle (moto_127cc, 3000 rpm):")
    print("| speed variation | two-mass bench, rigid node [N] | [% of peak] | one crank train [N] | [% of peak] |")
    print("|---|---|---|---|---|")
    old_node = dataclasses.replace(
        CrankTrainModel.from_params(MOTO), piston_mass_kg=0.2, rod_inertia_cg_kg_m2=UNIFORM_BAR
    )
    cyl = CylinderPressureModel(
        SIMPLE_COMBUSTION.replace(bore_m=2 * MOTO.piston_radius_m, stroke_m=0.05, rod_length_m=MOTO.rod_length_m)
    )
    for variation in (0.0, 0.1):
        motion = CrankMotion(3000.0, variation)
        t = np.arange(8000) * 2.5e-5
        theta, omega, alpha = motion.at(t)
        p = cyl.pressure_pa(theta)
        # A bench on the two-mass torque (0.2 kg + j mr, no big-end term) against a node on the rigid rod.
        fp = pin_force_n((p - 1e5) * MOTO.piston_area_m2, theta, omega, 0.2 + 0.4 * 0.35, 0.025, 0.15, alpha)
        torque_old = torque_from_pin_force_n_m(fp, theta, 0.025, 0.15)
        ref = forces_from_pressure(old_node, theta, omega, p, alpha).side_force_n
        err_old = np.abs(forces_from_torque(old_node, theta, omega, torque_old, alpha).side_force_n - ref).max()
        # Now: both from the parameters' crank train, through the squeeze stream (alpha from omega).
        engine = EngineExcitation(MOTO, motion)
        e = engine.at(t)
        wrapped = np.mod(e.theta_rad, 2 * math.pi)
        a = make_stream(MOTO, "squeeze").process(t, wrapped, e.torque_n_m, e.omega_rad_s, e.pressure_pa)
        b = make_stream(MOTO, "squeeze").process(t, wrapped, e.torque_n_m, e.omega_rad_s)
        peak = np.abs(a.extra["side_force_n"]).max()
        err_new = np.abs(a.extra["side_force_n"] - b.extra["side_force_n"]).max()
        print(
            f"| {variation:g} | {err_old:.1f} | {err_old / np.abs(ref).max() * 100:.1f} | {err_new:.2g} "
            f"| {err_new / peak * 100:.1g} |"
        )
    print()


def combustion() -> None:
    print("cylinder pressure, default bench case (moto_127cc / seed_127cc geometry, full load):")
    print("| combustion | peak [bar] | at [deg ATDC] | IMEP [bar] | motored peak [bar] |")
    print("|---|---|---|---|---|")
    geometry = {"bore_m": 2 * MOTO.piston_radius_m, "stroke_m": 2 * MOTO.crank_radius_m, "rod_length_m": 0.15}
    for name, cyl in (("burn centred at TDC, 225 J", SIMPLE_COMBUSTION), ("default", CylinderPressureParams())):
        fired = CylinderPressureModel(cyl.replace(**geometry))
        motored = CylinderPressureModel(cyl.replace(heat_release_j=0.0, **geometry))
        peak, at = fired.peak()
        print(f"| {name} | {peak / 1e5:.1f} | {at:.1f} | {fired.imep_pa() / 1e5:.2f} | {motored.peak()[0] / 1e5:.1f} |")
    print()


def options() -> None:
    print("options on (moto_127cc, squeeze, periodic steady state):")
    print("| case | running clearance [um] | film viscosity [mPa s] | peak abs(x) [um] | C(e) [N s/m] |")
    print("|---|---|---|---|---|")
    cases = [
        ("default (both off)", MOTO),
        (
            "cold 40 um, skirt 15e-6/K at 120 C, liner 11e-6/K at 100 C",
            MOTO.replace(
                clearance_cold_m=40e-6,
                piston_expansion_per_k=15e-6,
                piston_temperature_c=120.0,
                liner_temperature_c=100.0,
            ),
        ),
        ("shear thinning: Cross to the J300 HTHS (3.5 mPa s)", MOTO.replace(viscosity_shear_model="cross")),
    ]
    for name, params in cases:
        sol = pv.solve(params, model="squeeze", method="periodic")
        c = sol.extra["film_damping_n_s_per_m"]
        law = params.shear_thinning
        mu = params.viscosity * (1.0 if law is None else law.factor(sol.vy_m_per_s / params.clearance_m)) * 1e3
        mu_text = f"{np.min(mu):.2f}" if np.ptp(mu) == 0 else f"{np.min(mu):.2f} .. {np.max(mu):.2f}"
        print(
            f"| {name} | {params.clearance_m * 1e6:.2f} | {mu_text} "
            f"| {np.abs(sol.x_m).max() * 1e6:.3f} | {c.min():.3g} .. {c.max():.3g} |"
        )
    print()


if __name__ == "__main__":
    squeeze_steps()
    step_case()
    bench_torque()
    combustion()
    options()
