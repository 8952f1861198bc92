"""The `ilc` command: its JSON is what docs/ilc_command.md documents, its errors name the
problem."""

import json
import pathlib
import subprocess
import sys

import pytest

from ilc_core.cli import main

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"
JOINT_FIELDS = {"name", "model", "max_contraction", "max_contraction_hz", "bands_above_1",
                "bands_above_margin", "lifted_spectral_radius", "lifted_max_singular_value",
                "verdict", "summary"}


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
    status, out, _ = run_cli(capsys, "analyze", PARAMS / "oh_bien_suh_1988_two_link.yaml",
                             "--json")
    entry = json.loads(out)["joints"][0]
    assert status == 0 and JOINT_FIELDS <= set(entry)
    assert entry["max_contraction_hz"] is None and entry["lifted_spectral_radius"] is None
    assert 0.0 <= entry["max_contraction_time_s"] <= 1.0


def test_simulate_json_has_one_entry_per_trial_with_norms_per_joint(capsys):
    status, out, err = run_cli(capsys, "simulate", PARAMS / "deluca_paesano_ulivi_1989.yaml",
                               "--trials", 3, "--json")
    assert status == 0
    report = json.loads(out)
    assert [trial["trial"] for trial in report["trials"]] == [1, 2, 3]
    for trial in report["trials"]:
        assert set(trial["rms"]) == set(trial["max_abs"]) == {"joint2", "joint3"}
    assert report["trials"][2]["rms"]["joint2"] < report["trials"][0]["rms"]["joint2"]
    assert "trial" in err  # the per-trial progress went to stderr, keeping stdout JSON


def test_simulate_prints_the_error_per_trial_and_writes_the_plot(capsys, tmp_path):
    plot = tmp_path / "trials.png"
    status, out, err = run_cli(capsys, "simulate", PARAMS / "oh_bien_suh_1988_ltv.yaml", "--plot",
                               plot)
    assert status == 0
    lines = [line for line in out.splitlines() if line.strip()[:1].isdigit()]
    assert len(lines) == 10                      # scenario.trials
    assert "first met on trial" in out
    assert plot.stat().st_size > 10_000 and plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_overrides_and_variant_files_change_the_scenario(capsys):
    _, out, _ = run_cli(capsys, "analyze", PARAMS / "kavli_1992.yaml",
                        PARAMS / "variants/kavli_1992_6hz.yaml", "--set",
                        "certificate.window=none", "--json")
    report = json.loads(out)
    assert report["scenario"] == "kavli_1992_6hz"
    assert not any(entry["model"].startswith("window") for entry in report["joints"])


@pytest.mark.parametrize("arguments,message", [
    (["analyze", "params/missing.yaml"], "does not exist"),
    (["analyze", str(PARAMS / "kavli_1992.yaml"), "--set", "law.type=bogus"],
     "'law.type' is 'bogus'"),
    (["analyze", str(PARAMS / "kavli_1992.yaml"), "--set", "law.memory_filter.cutoff_hz=80"],
     "cutoff_hz"),
    (["simulate", str(PARAMS / "kavli_1992.yaml"), "--set", "plant.simulated_model=sideways"],
     "sideways"),
    (["analyze", str(PARAMS / "deluca_paesano_ulivi_1989.yaml"), "--set", "plant.inertia=[1.0]"],
     "one per joint"),
    (["analyze", str(PARAMS / "kavli_1992.yaml"), "--set", "noequals"], "name=value"),
    # arguments argparse refuses: one line too, not the usage
    (["simulate", str(PARAMS / "deluca_paesano_ulivi_1989.yaml"), "--trials", "0"],
     "ilc simulate: error: argument --trials: must be at least 1, got 0"),
    (["simulate", str(PARAMS / "deluca_paesano_ulivi_1989.yaml"), "--trials", "many"],
     "argument --trials"),
    (["bogus"], "invalid choice: 'bogus'"),
    ([], "COMMAND"),
    (["analyze"], "PARAMS"),
    (["analyze", str(PARAMS / "kavli_1992.yaml"), "--unknown-flag"], "--unknown-flag"),
    # files and scenario values that used to end in a traceback
    (["analyze", str(PARAMS)], "is a directory"),
    (["analyze", str(PARAMS / "kavli_1992.yaml"), "--plot", "certificate.bogus"],
     "--plot certificate.bogus: format"),
    (["analyze", str(PARAMS / "kavli_1992.yaml"), "--set", "plant.models=[]"],
     "'plant.models' is empty"),
    (["analyze", str(PARAMS / "kavli_1992.yaml"), "--set", "plant.ar.centred=[1.0, 2.0]"],
     "a0 .. a4"),
])
def test_bad_input_is_refused_naming_the_problem(capsys, arguments, message):
    status, _, err = run_cli(capsys, *arguments)
    assert status == 2
    assert message in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err


def test_unreadable_parameter_files_are_one_line_naming_the_file(capsys, tmp_path):
    broken = tmp_path / "broken.yaml"
    broken.write_text("scenario: [1\n")
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00")
    for path, message in ((broken, "not valid YAML"), (binary, "not UTF-8")):
        status, _, err = run_cli(capsys, "analyze", path)
        assert status == 2 and f"{path}" in err and message in err, err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err, err


def test_a_plot_that_cannot_be_written_is_refused_before_the_run(capsys, tmp_path):
    not_a_directory = tmp_path / "file"
    not_a_directory.write_text("")
    status, out, err = run_cli(capsys, "simulate", PARAMS / "deluca_paesano_ulivi_1989.yaml",
                               "--plot", not_a_directory / "trials.png")
    assert status == 2 and "is not a directory" in err and out == ""


def test_a_reference_without_motion_simulates_without_an_error_ratio(capsys):
    status, out, err = run_cli(capsys, "simulate", PARAMS / "deluca_paesano_ulivi_1989.yaml",
                               "--trials", 2, "--set", "reference.travel=[0.0, 0.0]")
    assert status == 0, err
    assert "trial 2 / trial 1 = nan" in out


def test_core_and_scenarios_never_import_rclpy():
    code = ("import sys, pkgutil, importlib, ilc_core, ilc_core.scenario\n"
            "for info in pkgutil.walk_packages(ilc_core.__path__, 'ilc_core.'):\n"
            "    importlib.import_module(info.name)\n"
            "import ilc_core.scenario.analysis, ilc_core.scenario.learning_run, ilc_core.cli\n"
            "print('rclpy' in sys.modules)")
    package_root = pathlib.Path(__file__).resolve().parents[1]
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            cwd=package_root, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "False"
