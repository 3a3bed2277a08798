"""The ``rodpump simulate`` command, run as a user runs it (a subprocess)."""

import json
import subprocess
import sys

import pytest

from tests.conftest import EXAMPLES

WELL = str(EXAMPLES / "seed_well_01.json")


def rodpump(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "cli", *args], capture_output=True, text=True, cwd=cwd, timeout=120)


def test_simulate_json_csv_and_plot(tmp_path):
    out, plot = tmp_path / "card.csv", tmp_path / "card.png"
    run = rodpump("simulate", "--well", WELL, "--condition", "gas_influence", "--severity", "0.4",
                  "--points", "150", "--out", str(out), "--plot", str(plot), "--json")
    assert run.returncode == 0, run.stderr
    summary = json.loads(run.stdout)
    assert summary["condition"] == "gas_influence"
    assert len(summary["position_m"]) == len(summary["load_n"]) == 150
    for key in ("polished_rod_load_max_n", "polished_rod_load_min_n", "plunger_stroke_m",
                "liquid_rate_m3_per_day", "static_load_max_n", "static_load_min_n"):
        assert isinstance(summary[key], float)
    assert summary["static_load_max_n"] > summary["static_load_min_n"] > 0
    assert out.read_text().splitlines()[0] == "time_s,position_m,load_n,pump_position_m,pump_load_n"
    assert len(out.read_text().splitlines()) == 151
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_gallery(tmp_path):
    target = tmp_path / "g.png"
    run = rodpump("simulate", "--well", WELL, "--gallery", str(target))
    assert run.returncode == 0, run.stderr
    assert target.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    "args, message",
    [
        (["--well", WELL, "--condition", "leaky_roof"], "unknown condition 'leaky_roof'"),
        (["--well", "/nonexistent/well.json", "--condition", "normal"], "cannot read well file"),
        (["--well", WELL, "--condition", "normal", "--severity", "3"], "--severity"),
        (["--well", WELL], "--condition or --gallery is required"),
    ],
)
def test_errors_exit_2_with_one_line(args, message):
    run = rodpump("simulate", *args)
    assert run.returncode == 2
    assert message in run.stderr
    assert len(run.stderr.strip().splitlines()) == 1
    assert "Traceback" not in run.stderr


@pytest.mark.parametrize("args, message", [
    (["simulate", "--well", WELL, "--condition", "normal", "--seed", "-1"], "--seed: must be 0 or more"),
    (["train-fleet", "--seed", "-1"], "--seed: must be 0 or more"),
    (["serve", "--port", "99999"], "--port: must lie in 1..65535"),
    (["api", "--port", "0"], "--port: must lie in 1..65535"),
])
def test_out_of_range_arguments_exit_2_with_one_line(args, message):
    run = rodpump(*args)
    assert run.returncode == 2 and message in run.stderr and "Traceback" not in run.stderr, run.stderr


@pytest.mark.parametrize("variable, value, message", [
    ("PORT", "abc", "PORT: "), ("WORKERS", "-1", "WORKERS: "), ("API_KEYS", "garbage", "API_KEYS: "),
])
def test_bad_settings_are_named_in_one_line(tmp_path, variable, value, message):
    import os

    env = {**os.environ, variable: value, "VAR_DIR": str(tmp_path)}
    run = subprocess.run([sys.executable, "-m", "cli", "serve"], capture_output=True, text=True, timeout=120,
                         env=env, cwd=tmp_path)
    assert run.returncode == 2 and "bad settings" in run.stderr and message in run.stderr, run.stderr
    assert len(run.stderr.strip().splitlines()) == 1 and "Traceback" not in run.stderr


@pytest.mark.parametrize("url, message", [("notaurl", "REDIS_URL: "), ("redis://127.0.0.1:1/0", "cannot reach Redis")])
def test_a_worker_with_a_wrong_redis_url_says_so_in_one_line(url, message):
    import os

    run = subprocess.run([sys.executable, "-m", "cli", "worker", "--burst"], capture_output=True, text=True,
                         timeout=120, env={**os.environ, "REDIS_URL": url})
    assert run.returncode == 2 and message in run.stderr and "Traceback" not in run.stderr, run.stderr


def test_bad_well_file_names_the_field(tmp_path):
    bad = json.loads((EXAMPLES / "seed_well_01.json").read_text())
    bad["rod_string"][0]["material"] = "bamboo"
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(bad))
    run = rodpump("simulate", "--well", str(path), "--condition", "normal")
    assert run.returncode == 2
    assert "rod_string[0].material" in run.stderr and "bamboo" in run.stderr
    path.write_text("{not json")
    run = rodpump("simulate", "--well", str(path), "--condition", "normal")
    assert run.returncode == 2 and "not valid JSON" in run.stderr
    path.write_bytes(b"\xff\xfe not text")
    run = rodpump("simulate", "--well", str(path), "--condition", "normal")
    assert run.returncode == 2 and "not UTF-8" in run.stderr and "Traceback" not in run.stderr
