"""What a new user trips on, as real subprocesses: each is one line naming what is wrong and a
documented exit code, nothing left under the final name, nothing silently accepted."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from mcap_util import replayed_recording

from piston_vib_core.params import ParameterError
from piston_vib_core.params_files import parse_override, parse_overrides, read_yaml_mapping

EXE = Path(sys.prefix) / "bin" / "piston-vib"
REPO = Path(__file__).resolve().parents[3]


def run(env: dict[str, str], *args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([str(EXE), *args], capture_output=True, text=True, env=env, timeout=timeout, check=False)


def one_line_error(res: subprocess.CompletedProcess[str], code: int, *needles: str) -> None:
    assert res.returncode == code, (res.returncode, res.stdout, res.stderr)
    assert "Traceback" not in res.stderr and "Warning" not in res.stderr, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("piston-vib "), res.stderr
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])


# ---- --set and parameter files ------------------------------------------------------------------
@pytest.mark.parametrize(
    ("sets", "needle"),
    [
        (["oil_temperature_c=80", "oil_temperature_c=90"], "oil_temperature_c=90: given twice"),
        (["oil_temperature_c=0x10"], "oil_temperature_c='0x10': a number in decimal notation"),
        (["oil_temperature_c=1_00"], "oil_temperature_c='1_00': a number in decimal notation"),
        (["viscosity_pa_s="], "viscosity_pa_s='': an empty value"),
    ],
)
def test_set_refuses_repeats_hex_and_empty_values(
    tmp_path: Path, subprocess_env: dict[str, str], sets: list[str], needle: str
) -> None:
    args = [a for s in sets for a in ("--set", s)]
    res = run(subprocess_env, "solve", *args, "--samples", "100", "--out", str(tmp_path / "o"))
    one_line_error(res, 2, needle)
    assert not (tmp_path / "o").exists()


def test_set_still_takes_decimal_numbers_null_and_words() -> None:
    assert parse_override("oil_temperature_c=16") == ("oil_temperature_c", 16)
    assert parse_override("clearance_m=2.2e-5") == ("clearance_m", 2.2e-5)
    assert parse_override("viscosity_pa_s=null") == ("viscosity_pa_s", None)
    assert parse_override("oil_grade=SAE30") == ("oil_grade", "SAE30")
    assert parse_overrides(["a=1", "b=2"]) == {"a": 1, "b": 2}


def test_a_key_twice_in_a_params_file_or_a_sweeps_vary_is_an_error(
    tmp_path: Path, subprocess_env: dict[str, str]
) -> None:
    plain = tmp_path / "p.yaml"
    plain.write_text("oil_temperature_c: 80\nclearance_m: 2.0e-5\noil_temperature_c: 90\n")
    with pytest.raises(ParameterError, match="duplicate key 'oil_temperature_c' at line 3"):
        read_yaml_mapping(plain)
    res = run(subprocess_env, "solve", "--params", str(plain), "--samples", "100", "--out", str(tmp_path / "o"))
    one_line_error(res, 2, "duplicate key 'oil_temperature_c'")
    spec = tmp_path / "spec.yaml"
    spec.write_text("model: squeeze\nvary:\n  oil_temperature_c: [80, 90]\n  oil_temperature_c: [100, 110]\n")
    res = run(subprocess_env, "sweep", str(spec), "--out", str(tmp_path / "sw"), "--dry-run")
    one_line_error(res, 2, "duplicate key 'oil_temperature_c'")


def test_fmu_refuses_a_setting_its_model_never_reads(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    out = tmp_path / "x.fmu"
    res = run(subprocess_env, "fmu", "-o", str(out), "--model", "squeeze", "--set", "film_solver=table")
    one_line_error(res, 2, "--set film_solver: not used by the squeeze model's FMU")
    assert list(tmp_path.iterdir()) == []


def test_an_imep_in_the_models_jump_is_refused_not_marked_ok() -> None:
    from piston_vib_core.engine.load import engine_cylinder_params, heat_release_for_imep, imep_pa

    cyl = engine_cylinder_params(pv_preset("moto_127cc"))
    motored = imep_pa(cyl.replace(heat_release_j=0.0))
    fired = imep_pa(cyl.replace(heat_release_j=1e-9))
    assert fired > motored  # the jump the model has between no and the least firing
    with pytest.raises(ValueError, match="no heat release gives it"):
        heat_release_for_imep(cyl, 0.5 * (motored + fired))
    q = heat_release_for_imep(cyl, 5e5)  # outside the jump: met
    assert imep_pa(cyl.replace(heat_release_j=q)) == pytest.approx(5e5, rel=1e-9)


def pv_preset(name: str):
    from piston_vib_core.params_files import load_preset

    return load_preset(name)


# ---- demo, play, record ------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--rate", "0"], "--rate=0.0"),
        (["--duration", "-1"], "--duration must be a number of seconds > 0"),
        (["--duration", "0"], "--duration must be a number of seconds > 0"),
        (["--out", "FILE"], "is a file; give a folder"),
    ],
)
def test_demo_refuses_what_it_cannot_run(
    tmp_path: Path, subprocess_env: dict[str, str], args: list[str], needle: str
) -> None:
    existing = tmp_path / "existing"
    existing.write_text("x")
    args = [str(existing) if a == "FILE" else a for a in args]
    if "--out" not in args:
        args += ["--out", str(tmp_path / "demo")]
    res = run(subprocess_env, "demo", *args)
    one_line_error(res, 2, needle)
    assert existing.read_text() == "x" and not (tmp_path / "demo").exists()


@pytest.fixture(scope="module")
def small_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A recording of crank inputs under /bench (replay of a tiny CSV: no ROS graph needed)."""
    return replayed_recording(tmp_path_factory.mktemp("rec"), 200)


@pytest.mark.parametrize(
    ("remap", "needle"),
    [
        (["/", "bad ns!"], "--remap-ns TO 'bad ns!': not a ROS namespace"),
        (["/wrong", "/x"], "--remap-ns /wrong: no topic to play lies under it"),
    ],
)
def test_play_refuses_a_bad_or_unmatched_remap(
    small_recording: Path, subprocess_env: dict[str, str], remap: list[str], needle: str
) -> None:
    res = run(subprocess_env, "play", str(small_recording), "--remap-ns", *remap)
    one_line_error(res, 2, needle)


def test_record_refuses_a_bad_topic_and_an_empty_run(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    out = tmp_path / "r.mcap"
    res = run(subprocess_env, "record", "-o", str(out), "bad topic")
    one_line_error(res, 2, "topic 'bad topic': not a ROS topic name")
    res = run(subprocess_env, "record", "-o", str(out), "/t_nobody_publishes_this", "--duration", "1")
    one_line_error(res, 1, "no message on /t_nobody_publishes_this within --duration 1 s: nothing recorded")
    assert list(tmp_path.iterdir()) == []  # no empty MCAP under the final name, no .part


# ---- measurement files -------------------------------------------------------------------------
def test_a_time_column_whose_name_says_ms_needs_the_unit(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    csv = tmp_path / "bench.csv"
    csv.write_text("time_ms,angle,torque\n" + "".join(f"{i},{i * 18 % 720},5\n" for i in range(100)))
    base = ["replay", "--input", str(csv), "-o", str(tmp_path / "o.mcap")]
    roles = ["theta_rad=angle[deg]", "torque_n_m=torque[N m]"]
    res = run(subprocess_env, *base, "--map", "t_s=time_ms", *roles)
    one_line_error(res, 2, "channel 'time_ms' (t_s) has no unit but its name says ms", "t_s=time_ms[ms]")
    res = run(subprocess_env, *base, "--map", *roles)  # the default time column: the same rule
    one_line_error(res, 2, "its name says ms")
    res = run(subprocess_env, *base, "--map", "t_s=time_ms[ms]", *roles)
    assert res.returncode == 0, res.stderr
    assert "over 0.099 s" in res.stdout, res.stdout  # milliseconds read as milliseconds


def test_a_csv_with_a_header_only_is_one_line(tmp_path: Path, subprocess_env: dict[str, str]) -> None:
    csv = tmp_path / "empty.csv"
    csv.write_text("time,angle,torque\n")
    res = run(subprocess_env, "replay", "--input", str(csv), "--map", "theta_rad=angle[deg]", "torque_n_m=torque[N m]",
              "-o", str(tmp_path / "o.mcap"))  # fmt: skip
    one_line_error(res, 2, "no rows of numbers below the header")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.csv"]


# ---- info, --version ---------------------------------------------------------------------------
def test_info_names_the_namespace_and_version_is_printed(small_recording: Path, subprocess_env: dict[str, str]):
    res = run(subprocess_env, "info", str(small_recording))
    assert res.returncode == 0 and "\nNamespace: /\n" in res.stdout, res.stdout
    res = run(subprocess_env, "--version")
    assert res.returncode == 0 and res.stdout.startswith("piston-vib 0.") and res.stdout.count("\n") == 1
    node = Path(sys.prefix) / "bin" / "piston_dynamics_node"
    res = subprocess.run([str(node), "--version"], capture_output=True, text=True, timeout=60, env=subprocess_env)
    assert res.returncode == 0 and res.stdout.startswith("piston_dynamics_node 0."), res.stderr


def test_bench_runner_says_which_target_was_missed() -> None:
    import importlib.util

    spec = importlib.util.spec_from_file_location("run_all", REPO / "bench" / "run_all.py")
    assert spec is not None and spec.loader is not None
    run_all = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(run_all)
    line = "RESULT drops_1khz=0 p50_ms_1khz=0.470 p99_ms_1khz=1.6 ratio_vs_echo=0.58 batched_samples_per_s=580000"
    assert run_all.missed_targets("node_latency.py", line) == ["ratio_vs_echo=0.58 (target >= 0.8)"]
    assert run_all.missed_targets("node_latency.py", line.replace("0.58", "0.87")) == []
    assert run_all.missed_targets("soak.py", "RESULT rss_growth_pct=0.88") == ["lost=(absent) (target <= 0)"]
    assert set(run_all.TARGETS) <= set(run_all.ORDER)
