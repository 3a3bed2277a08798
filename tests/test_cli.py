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
