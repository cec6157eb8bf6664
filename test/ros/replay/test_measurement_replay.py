"""piston-vib replay --input: bench measurement files (MDF4, CSV) in bench units drive the model.

The files are written the way bench software writes them (asammdf for MDF4 with an indicating
group at a higher rate than the slow channels; CSV with `;` and decimal commas, units in the
header or in a second header row); the output MCAP is read back with mcap_ros2 and compared
with the core run on the same samples converted by hand.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from mcap_util import assert_one_line_error, run_cli

from piston_vib_core.params_files import load_preset
from piston_vib_core.stream import make_stream
from piston_vib_ros import topics

RATE_HZ = 20_000.0
N = 4000


def _bench_signals() -> dict[str, np.ndarray]:
    t = np.arange(N) / RATE_HZ
    rpm = 3000.0 * (1 + 0.03 * np.sin(2 * math.pi * 25 * t))
    ca_deg = np.degrees(np.cumsum(np.concatenate(([0.0], rpm[:-1] * 2 * math.pi / 60 / RATE_HZ))))
    ca_deg = np.mod(ca_deg, 720.0)  # indicating systems count 0..720 deg
    tq_nm = 12 + 30 * np.sin(np.radians(ca_deg))
    p_bar = 1.0 + 45 * np.exp(-(((np.radians(ca_deg) - 0.3) / 0.4) ** 2))
    return {"t": t, "ca": ca_deg, "rpm": rpm, "tq": tq_nm, "p": p_bar}


def _decoded(path: Path) -> dict[str, list]:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out: dict[str, list] = {}
    with path.open("rb") as f:
        for _, ch, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            out.setdefault(ch.topic, []).append(msg)
    return out


def _check_output(out: Path, sig: dict[str, np.ndarray], start_ns: int, model: str, preset: str, theta_si) -> None:
    msgs = _decoded(out)
    js = msgs["/" + topics.JOINT_STATE_TOPIC]
    stamps = np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in js])
    np.testing.assert_array_equal(stamps, start_ns + np.rint(sig["t"] * 1e9).astype(np.int64))
    theta = np.array([m.position[0] for m in js])
    omega = np.array([m.velocity[0] for m in js])
    torque = np.array([m.effort[0] for m in js])
    pressure = np.array([m.fluid_pressure for m in msgs["/" + topics.PRESSURE_TOPIC]])
    np.testing.assert_allclose(theta, theta_si, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(omega, sig["rpm"] * 2 * math.pi / 60, rtol=1e-12)
    np.testing.assert_allclose(torque, sig["tq"], rtol=1e-12)
    np.testing.assert_allclose(pressure, sig["p"] * 1e5, rtol=1e-12)
    ref = make_stream(load_preset(preset), model).process(
        (stamps - stamps[0]) * 1e-9, theta_si, sig["tq"], sig["rpm"] * 2 * math.pi / 60, sig["p"] * 1e5
    )
    disp = msgs["/" + topics.DISPLACEMENT_TOPIC]
    wrench = msgs["/" + topics.WRENCH_TOPIC]
    assert len(disp) == len(wrench) == N
    for got, want in (
        ([m.vector.x for m in disp], ref.x_m),
        ([m.vector.y for m in disp], ref.y_m),
        ([m.wrench.force.x for m in wrench], ref.fx_n),
        ([m.wrench.force.y for m in wrench], ref.fy_n),
    ):
        scale = float(np.abs(want).max())
        assert scale > 0
        np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * scale)


def test_csv_in_bench_units_with_decimal_commas(tmp_path: Path) -> None:
    sig = _bench_signals()
    path = tmp_path / "bench.csv"
    lines = ["Zeit [s];KW [°CA];Drehzahl [1/min];Md [Nm];p_zyl [bar]"]
    lines += [
        ";".join(repr(float(v)).replace(".", ",") for v in row)
        for row in zip(sig["t"], sig["ca"], sig["rpm"], sig["tq"], sig["p"], strict=True)
    ]
    path.write_text("\n".join(lines) + "\n", encoding="latin-1")
    out = tmp_path / "out.mcap"
    proc = run_cli(
        "replay", "--input", str(path), "-o", str(out), "--model", "squeeze", "--preset", "moto_127cc",
        "--map", "theta_rad=KW", "torque_n_m=Md", "omega_rad_s=Drehzahl", "pressure_pa=p_zyl",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert f"{N} samples over" in proc.stdout and "p_zyl [bar] -> pressure_pa" in proc.stdout
    _check_output(out, sig, 0, "squeeze", "moto_127cc", np.radians(sig["ca"]))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.csv", "out.mcap"]  # the temporary input is gone


def test_csv_with_a_units_row_and_units_in_the_map(tmp_path: Path) -> None:
    sig = _bench_signals()
    path = tmp_path / "bench.csv"
    lines = ["time_ms,angle,n,torque,pcyl", "ms,,rpm,N*m,kPa"]
    lines += [
        ",".join(repr(float(v)) for v in (t * 1e3, ca, n, tq, p * 100))
        for t, ca, n, tq, p in zip(sig["t"], sig["ca"], sig["rpm"], sig["tq"], sig["p"], strict=True)
    ]
    path.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out.mcap"
    proc = run_cli(
        "replay", "--input", str(path), "-o", str(out), "--quiet",
        "--map", "t_s=time_ms", "theta_rad=angle[deg]", "torque_n_m=torque", "omega_rad_s=n", "pressure_pa=pcyl",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    _check_output(out, sig, 0, "seed", "seed_127cc", np.radians(sig["ca"]))


def _write_mdf(path: Path, sig: dict[str, np.ndarray], start_ns: int, *, backwards: bool = False) -> None:
    import datetime as dt

    from asammdf import MDF, Signal

    mdf = MDF(version="4.10")
    mdf.header.start_time = dt.datetime.fromtimestamp(start_ns // 10**9, tz=dt.UTC)
    t = sig["t"].copy()
    if backwards:
        t[1000] = t[998]
    slow = slice(None, None, 4)  # speed and torque at a quarter of the indicating rate
    mdf.append(
        [
            Signal(sig["rpm"][slow], t[slow], name="n_eng", unit="rpm"),
            Signal(sig["tq"][slow], t[slow], name="M_eng", unit="N m"),
        ],
        acq_name="ECU",
        common_timebase=True,
    )
    mdf.append(
        [Signal(sig["ca"], t, name="CA", unit="deg"), Signal(sig["p"], t, name="P_CYL1", unit="bar")],
        acq_name="indicating",
        common_timebase=True,
    )
    mdf.save(path, overwrite=True)


def test_mdf4_channels_on_two_time_bases(tmp_path: Path) -> None:
    sig = _bench_signals()
    start_ns = 1_797_000_000 * 1_000_000_000
    path = tmp_path / "bench.mf4"
    _write_mdf(path, sig, start_ns)
    out = tmp_path / "out.mcap"
    proc = run_cli(
        "replay", "--input", str(path), "-o", str(out),
        "--map", "theta_rad=CA", "torque_n_m=M_eng", "omega_rad_s=n_eng", "pressure_pa=P_CYL1",
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "M_eng interpolated onto the angle's time base" in proc.stdout
    # the slow channels, interpolated linearly onto the indicating time base (NaN past their last sample)
    slow_t = sig["t"][::4]
    for key, mdf_name in (("tq", "M_eng"), ("rpm", "n_eng")):
        sig[key] = np.interp(sig["t"], slow_t, sig[key][::4], right=np.nan)
        assert mdf_name
    tail = np.isnan(sig["tq"])
    assert tail.sum() == 3  # beyond the last slow sample: dropped by the pipeline and counted
    assert "dropped: non_finite 3" in proc.stdout
    keep = ~tail
    msgs = _decoded(out)
    js = msgs["/" + topics.JOINT_STATE_TOPIC]
    assert len(js) == N and len(msgs["/" + topics.DISPLACEMENT_TOPIC]) == N - 3
    sig = {k: v[keep] for k, v in sig.items()}
    # compare the solved part: drop the NaN rows from the recording's view too
    stamps = np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec for m in js])[keep]
    np.testing.assert_array_equal(stamps, start_ns + np.rint(sig["t"] * 1e9).astype(np.int64))
    ref = make_stream(load_preset(), "seed").process(
        (stamps - stamps[0]) * 1e-9, np.radians(sig["ca"]), sig["tq"], sig["rpm"] * 2 * math.pi / 60, sig["p"] * 1e5
    )
    x = np.array([m.vector.x for m in msgs["/" + topics.DISPLACEMENT_TOPIC]])
    np.testing.assert_allclose(x, ref.x_m, rtol=1e-9, atol=1e-9 * float(np.abs(ref.x_m).max()))


@pytest.mark.parametrize(
    ("maps", "fragment"),
    [
        (["theta_rad=CA", "torque_n_m=M_motor"], "no channel 'M_motor' (torque_n_m); it has: CA, M_eng"),
        (["theta_rad=CA[grad]", "torque_n_m=M_eng"], "unknown angle unit 'grad'"),
        (["theta_rad=CA", "torque_n_m=M_eng[lbf ft]"], "unknown torque unit 'lbf ft'"),
        (["theta_rad=CA", "torque_n_m=M_eng", "pressure_pa=P_CYL1[psia]"], "unknown pressure unit 'psia'"),
        (["theta_rad=CA"], "torque_n_m must be mapped"),
        (["theta_rad=CA", "torque_n_m=M_eng", "speed=n_eng"], "unknown role 'speed'"),
    ],
)
def test_bad_mappings_are_one_line_exit_2(tmp_path: Path, maps: list[str], fragment: str) -> None:
    path = tmp_path / "bench.mf4"
    _write_mdf(path, _bench_signals(), 1_797_000_000 * 10**9)
    proc = run_cli("replay", "--input", str(path), "-o", str(tmp_path / "out.mcap"), "--map", *maps)
    assert proc.returncode == 2
    assert_one_line_error(proc, fragment)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bench.mf4"]


def test_time_going_backwards_missing_units_and_bad_files_are_one_line_exit_2(tmp_path: Path) -> None:
    sig = _bench_signals()
    mdf = tmp_path / "back.mf4"
    _write_mdf(mdf, sig, 0, backwards=True)
    out = str(tmp_path / "out.mcap")
    proc = run_cli("replay", "--input", str(mdf), "-o", out, "--map", "theta_rad=CA", "torque_n_m=M_eng")
    assert proc.returncode == 2
    assert_one_line_error(proc, "time goes backwards at sample 1000")
    csv = tmp_path / "back.csv"
    csv.write_text("t [s],CA [deg],T [N m]\n0.0,0,1\n0.001,1,1\n0.0005,2,1\n")
    proc = run_cli("replay", "--input", str(csv), "-o", out, "--map", "theta_rad=CA", "torque_n_m=T")
    assert proc.returncode == 2
    assert_one_line_error(proc, "column 't'", "time goes backwards at sample 2 (0.001 s, then 0.0005 s)")
    nounit = tmp_path / "nounit.csv"
    nounit.write_text("t,CA,T\n0.0,0,1\n0.001,1,1\n")
    proc = run_cli("replay", "--input", str(nounit), "-o", out, "--map", "theta_rad=CA", "torque_n_m=T[Nm]")
    assert proc.returncode == 2
    assert_one_line_error(proc, "channel 'CA' (theta_rad) has no unit", "theta_rad=CA[rad]")
    junk = tmp_path / "junk.mf4"
    junk.write_bytes(b"not an MDF file at all" * 10)
    proc = run_cli("replay", "--input", str(junk), "-o", out, "--map", "theta_rad=CA", "torque_n_m=T")
    assert proc.returncode == 2
    assert_one_line_error(proc, "not a readable MDF file")
    assert not (tmp_path / "out.mcap").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_replay_arguments_say_what_is_missing(tmp_path: Path) -> None:
    csv = tmp_path / "a.csv"
    csv.write_text("t [s],CA [rad],T [N m]\n0,0,1\n")
    out = str(tmp_path / "o.mcap")
    assert_one_line_error(run_cli("replay", "-o", out), "give the recording to replay")
    assert_one_line_error(run_cli("replay", "--input", str(csv), "-o", out), "--input needs --map")
    assert_one_line_error(run_cli("replay", str(csv), "-o", out, "--map", "theta_rad=CA"), "--map applies to --input")
    assert_one_line_error(
        run_cli("replay", str(csv), "--input", str(csv), "-o", out, "--map", "theta_rad=CA", "torque_n_m=T"),
        "not both",
    )
