"""The `ilc` command: its JSON is what the README documents, its errors name the problem."""

import json
import pathlib
import subprocess
import sys

import pytest

from ilc_core.cli import main

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"
JOINT_FIELDS = {"name", "model", "max_contraction", "max_contraction_hz", "bands_above_1", "bands_above_margin",
                "lifted_spectral_radius", "lifted_max_singular_value", "verdict", "summary"}


def run_cli(capsys, *arguments):
    status = main([str(argument) for argument in arguments])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_analyze_json_has_the_documented_fields(capsys):
    status, out, _ = run_cli(capsys, "analyze", PARAMS / "kavli_1992.yaml", "--json")
    assert status == 0
    report = json.loads(out)
    assert report["verdict"] in ("converges_monotonically", "converges", "may_diverge")
    assert report["law"] == "kavli" and report["n_samples"] == 301
    models = {entry["model"]: entry for entry in report["joints"]}
    assert {"centred", "retracted", "extended"} <= set(models)
    for entry in report["joints"]:
        assert JOINT_FIELDS <= set(entry) and entry["name"] == "axis1"
    assert models["extended"]["lifted_spectral_radius"] < 1.0
    assert models["extended"]["bands_above_1"] == []


def test_analyze_json_of_a_time_varying_scenario(capsys):
    status, out, _ = run_cli(capsys, "analyze", PARAMS / "oh_bien_suh_1988_two_link.yaml", "--json")
    entry = json.loads(out)["joints"][0]
    assert status == 0 and JOINT_FIELDS <= set(entry)
    assert entry["max_contraction_hz"] is None and entry["lifted_spectral_radius"] is None
    assert 0.0 <= entry["max_contraction_time_s"] <= 1.0


def test_simulate_json_has_one_entry_per_trial_with_norms_per_joint(capsys):
    status, out, err = run_cli(capsys, "simulate", PARAMS / "deluca_paesano_ulivi_1989.yaml", "--trials", 3, "--json")
    assert status == 0
    report = json.loads(out)
    assert [trial["trial"] for trial in report["trials"]] == [1, 2, 3]
    for trial in report["trials"]:
        assert set(trial["rms"]) == set(trial["max_abs"]) == {"joint2", "joint3"}
    assert report["trials"][2]["rms"]["joint2"] < report["trials"][0]["rms"]["joint2"]
    assert "trial" in err  # the per-trial progress went to stderr, keeping stdout JSON


def test_simulate_prints_the_error_per_trial_and_writes_the_plot(capsys, tmp_path):
    plot = tmp_path / "trials.png"
    status, out, err = run_cli(capsys, "simulate", PARAMS / "oh_bien_suh_1988_ltv.yaml", "--plot", plot)
    assert status == 0
    lines = [line for line in out.splitlines() if line.strip()[:1].isdigit()]
    assert len(lines) == 10                      # scenario.trials
    assert "first met on trial" in out
    assert plot.stat().st_size > 10_000 and plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_overrides_and_variant_files_change_the_scenario(capsys):
    _, out, _ = run_cli(capsys, "analyze", PARAMS / "kavli_1992.yaml", PARAMS / "variants/kavli_1992_6hz.yaml",
                        "--set", "certificate.window=none", "--json")
    report = json.loads(out)
    assert report["scenario"] == "kavli_1992_6hz"
    assert not any(entry["model"].startswith("window") for entry in report["joints"])


@pytest.mark.parametrize("arguments,message", [
    (["analyze", "params/missing.yaml"], "does not exist"),
    (["analyze", str(PARAMS / "kavli_1992.yaml"), "--set", "law.type=bogus"], "'law.type' is 'bogus'"),
    (["analyze", str(PARAMS / "kavli_1992.yaml"), "--set", "law.memory_filter.cutoff_hz=80"], "cutoff_hz"),
    (["simulate", str(PARAMS / "kavli_1992.yaml"), "--set", "plant.simulated_model=sideways"], "sideways"),
    (["analyze", str(PARAMS / "deluca_paesano_ulivi_1989.yaml"), "--set", "plant.inertia=[1.0]"], "one per joint"),
    (["analyze", str(PARAMS / "kavli_1992.yaml"), "--set", "noequals"], "name=value"),
])
def test_bad_input_is_refused_naming_the_problem(capsys, arguments, message):
    status, _, err = run_cli(capsys, *arguments)
    assert status == 2
    assert message in err and "Traceback" not in err


def test_core_and_scenarios_never_import_rclpy():
    code = ("import sys, pkgutil, importlib, ilc_core, ilc_core.scenario\n"
            "for info in pkgutil.walk_packages(ilc_core.__path__, 'ilc_core.'):\n"
            "    importlib.import_module(info.name)\n"
            "import ilc_core.scenario.analysis, ilc_core.scenario.learning_run, ilc_core.cli\n"
            "print('rclpy' in sys.modules)")
    package_root = pathlib.Path(__file__).resolve().parents[1]
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=package_root,
                            timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "False"
