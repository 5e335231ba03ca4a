"""One command-line grammar (docs/cli.md): the shared options of every sub-command, the one
torque-noise spelling, and the old spellings kept one release as hidden, announced aliases."""

import argparse
import json

import numpy as np
import pytest

from dynid_env import paper_setup
from dynid_env.cli import build_parser, main
from dynid_env.cli._common import parse_noise_level
from dynid_env.errors import InputError

ROBOT_COMMANDS = ("design", "model", "collect", "identify", "validate")
WRITING_COMMANDS = ("design", "collect", "identify", "validate", "compare", "paper")
NOISE_COMMANDS = ("design", "collect", "identify")


def subparsers() -> dict[str, argparse.ArgumentParser]:
    (action,) = [a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


def option(parser, flag):
    found = [a for a in parser._actions if flag in a.option_strings]
    return found[0] if found else None


def test_discovery_lists_the_commands_not_the_helper_modules():
    names = set(subparsers())
    assert names >= set(ROBOT_COMMANDS) | set(WRITING_COMMANDS) | {"plugins"}
    assert not any(n.startswith("_") for n in names)


@pytest.mark.parametrize("command", ROBOT_COMMANDS)
def test_every_command_with_a_robot_takes_r_robot_and_tip_link(command):
    p = subparsers()[command]
    robot = option(p, "--robot")
    assert robot is not None and robot.option_strings == ["-r", "--robot"] and robot.dest == "robot"
    assert robot.default is None and robot.metavar == "ROBOT"
    assert option(p, "--tip-link").dest == "tip_link"
    assert p.parse_args(["-r", "kuka_iiwa", *(["x"] * _positionals(p))]).robot == "kuka_iiwa"


@pytest.mark.parametrize("command", WRITING_COMMANDS)
def test_every_writing_command_takes_o_out(command):
    p = subparsers()[command]
    out = option(p, "--out")
    assert out is not None and out.option_strings == ["-o", "--out"] and out.dest == "out"
    # -o means the output and nothing else (design's --option has no short form)
    assert [a.dest for a in p._actions if "-o" in a.option_strings] == ["out"]
    args = p.parse_args([*(["x"] * _positionals(p)), "-o", "somewhere"])
    assert str(args.out) == "somewhere"


@pytest.mark.parametrize("command", NOISE_COMMANDS)
def test_one_noise_spelling_and_old_spellings_hidden_from_help(command):
    p = subparsers()[command]
    assert option(p, "--noise-var").dest == "noise_var" and option(p, "--noise-std").dest == "noise_std"
    assert "N^2 m^2" in option(p, "--noise-var").help
    text = p.format_help()
    for old in ("--sigma ", "--sigma2", "--noise ", "--output"):
        assert old not in text
    assert "--noise-var" in text and "-r ROBOT, --robot ROBOT" in text and "-o PATH, --out PATH" in text


def _positionals(p) -> int:
    return sum(1 for a in p._actions if not a.option_strings and a.help is not argparse.SUPPRESS)


def _public(ns) -> dict:
    return {k: v for k, v in vars(ns).items() if not k.startswith("_") and k != "legacy_robot"}


@pytest.mark.parametrize("old, new, announced", [
    (["design", "kuka_iiwa"], ["design", "-r", "kuka_iiwa"], "use -r/--robot ROBOT"),
    (["model", "my_arm.urdf", "--json"], ["model", "--robot", "my_arm.urdf", "--json"], "use -r/--robot ROBOT"),
    (["design", "--sigma", "0.5,0.05"], ["design", "--noise-var", "0.5,0.05"], "--sigma is deprecated, use --noise-var"),
    (["design", "--sigma2", "0.5", "0.05"], ["design", "--noise-var", "0.5,0.05"], "--sigma2 is deprecated, use --noise-var"),
    (["identify", "r.npz", "--sigma2", "5.0832", "0.0499"], ["identify", "r.npz", "--noise-var", "5.0832,0.0499"],
     "--sigma2 is deprecated, use --noise-var"),
    (["identify", "r.npz", "--sigma2", "5.0832,0.0499"], ["identify", "r.npz", "--noise-var", "5.0832,0.0499"],
     "--sigma2 is deprecated"),
    (["identify", "r.npz", "--sigma", "0.7"], ["identify", "r.npz", "--noise-var", "0.7"], "--sigma is deprecated"),
    (["collect", "t.json", "-o", "r.npz", "--noise", "0.1,0.2"], ["collect", "t.json", "-o", "r.npz", "--noise-std", "0.1,0.2"],
     "--noise is deprecated, use --noise-std"),
    (["collect", "t.json", "--output", "r.npz"], ["collect", "t.json", "-o", "r.npz"], "--output is deprecated, use -o/--out"),
    (["design", "-o", "omega2=-70", "-o", "x=1"], ["design", "--option", "omega2=-70", "--option", "x=1"],
     "-o KEY=VALUE is deprecated, use --option KEY=VALUE"),
])
def test_old_spellings_parse_the_same_and_say_so_once(capsys, old, new, announced):
    parser = build_parser()
    expected = _public(parser.parse_args(new))
    assert capsys.readouterr().err == ""
    assert _public(parser.parse_args(old)) == expected
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and announced in err[0] and err[0].startswith("dynid: warning:")


def test_design_o_without_equals_is_the_output_and_says_nothing(capsys):
    args = build_parser().parse_args(["design", "-o", "f1_design", "--option", "omega2=-70"])
    assert args.out == "f1_design" and args.option == ["omega2=-70"]
    assert capsys.readouterr().err == ""


def test_two_different_robots_are_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["design", "planar2", "-r", "kuka_iiwa"])
    assert exc.value.code == 2 and "two robots given" in capsys.readouterr().err
    # the same robot twice is fine (a script half-way through the migration)
    assert build_parser().parse_args(["design", "planar2", "-r", "planar2"]).robot == "planar2"


def test_noise_var_and_std_exclude_each_other_and_the_old_spellings(capsys):
    for argv in (["design", "--noise-var", "1", "--noise-std", "1"], ["design", "--noise-var", "1", "--sigma", "1"],
                 ["identify", "r.npz", "--noise-var", "1", "--noise-from", "n.npz"]):
        with pytest.raises(SystemExit):
            build_parser().parse_args(argv)
        assert "not allowed with argument" in capsys.readouterr().err


def test_parse_noise_level_broadcasts_words_and_std():
    assert parse_noise_level("0.5", 3) == (0.5, 0.5, 0.5)
    assert parse_noise_level("5.0832,0.0499", 2) == (5.0832, 0.0499)
    assert parse_noise_level("paper", 2) == paper_setup.SIGMA2
    assert parse_noise_level("paper", 2, std=True) == paper_setup.SIGMA2  # 'paper' is the same noise either way
    assert parse_noise_level("0.5,2", 2, std=True) == (0.25, 4.0)
    assert parse_noise_level("off", 2, allow_off=True) == (0.0, 0.0)
    assert parse_noise_level("0,1", 2, allow_off=True) == (0.0, 1.0)


@pytest.mark.parametrize("text, kw, message", [
    ("5.0832,0.0499", dict(robot="kuka_iiwa"), "--noise-var: expected 1 or 7 comma-separated variances (N^2 m^2) "
                                               "for kuka_iiwa's 7 joints, got 2"),
    ("paper", {}, "--noise-var paper is the paper's 2 per-joint variances"),
    ("1;2", {}, "--noise-var: expected per-joint variances (N^2 m^2) as one number or comma-separated numbers, "
                "or 'paper', got '1;2'"),
    ("off", {}, "got 'off'"),
    ("1,0,1,1,1,1,1", {}, "expected finite variances (N^2 m^2) > 0, got 0.0 for joint 2"),
    ("1,nan,1,1,1,1,1", dict(allow_off=True), "expected finite variances (N^2 m^2) >= 0, got nan for joint 2"),
    ("-1", dict(std=True, option="--noise-std"), "--noise-std: expected finite standard deviations (N m) > 0, got -1.0"),
])
def test_noise_errors_name_the_option_and_what_was_expected(text, kw, message):
    with pytest.raises(InputError) as exc:
        parse_noise_level(text, 7, **kw)
    assert message in str(exc.value)


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    from dynid_env.identification.identify import resolve_model
    from dynid_env.model.robots import load_robot
    from dynid_env.paper.identification_study import random_trajectory, simulate_recording

    model = resolve_model("planar2", "paper")
    model.limits = load_robot("planar2").limits
    rec = simulate_recording(random_trajectory(model.limits, seed=1), periods=2,
                             noise_std=np.sqrt(paper_setup.SIGMA2), seed=0, source="model", paper_model=model)
    return str(rec.save(tmp_path_factory.mktemp("grammar") / "ident.npz"))


def test_identify_takes_the_design_spelling_of_the_noise(recording, tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["identify", recording, "--noise-var", "5.0832,0.0499", "-o", str(out)]) == 0
    assert capsys.readouterr().err == ""
    assert json.loads(out.read_text())["sigma2_assumed"] == [5.0832, 0.0499]
    old = tmp_path / "old.json"
    assert main(["identify", recording, "--sigma2", "5.0832", "0.0499", "-o", str(old)]) == 0
    assert "--sigma2 is deprecated, use --noise-var" in capsys.readouterr().err
    assert json.loads(old.read_text())["theta"] == json.loads(out.read_text())["theta"]
    assert main(["identify", recording, "--noise-var", "5.0832,0.0499,1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["dynid identify: error: --noise-var: expected 1 or 2 comma-separated variances (N^2 m^2) for "
                   "planar2's 2 joints, got 3 ('5.0832,0.0499,1')"]


def test_design_refuses_a_wrong_noise_count_before_optimising(tmp_path, capsys):
    assert main(["design", "-r", "planar2", "--noise-var", "1,2,3", "-o", str(tmp_path / "d")]) == 2
    assert "--noise-var: expected 1 or 2 comma-separated variances" in capsys.readouterr().err
    assert not (tmp_path / "d").exists()


def test_validate_writes_its_json_to_out_and_checks_a_given_robot(recording, tmp_path, capsys):
    result = tmp_path / "r.json"
    assert main(["identify", recording, "--noise-var", "paper", "-o", str(result)]) == 0
    out = tmp_path / "v" / "validation.json"
    assert main(["validate", str(result), recording, "-r", "planar2", "-o", str(out)]) == 0
    assert len(json.loads(out.read_text())["rms"]) == 2
    capsys.readouterr()
    assert main(["validate", str(result), recording, "-r", "kuka_iiwa"]) == 2
    err = capsys.readouterr().err.strip().splitlines()  # a 7-joint arm cannot carry planar2's parameters
    assert len(err) == 1 and err[0].startswith("dynid validate: error:") and "'kuka_iiwa' has 7 joints" in err[0]


SUITE = """
name = "grammar"
[[criteria]]
name = "cond"
[[estimators]]
name = "ols"
[noise]
{key} = [[5.0832, 0.0499], [8.0, 1.0]]
"""


def test_suite_variances_and_the_deprecated_levels_key(tmp_path):
    from dynid_env.suite import load_suite

    new, old = tmp_path / "new.toml", tmp_path / "old.toml"
    new.write_text(SUITE.format(key="variances"))
    old.write_text(SUITE.format(key="levels"))
    notes_new, notes_old = [], []
    spec_new, spec_old = load_suite(new, notes=notes_new), load_suite(old, notes=notes_old)
    assert spec_new.levels == spec_old.levels == ((5.0832, 0.0499), (8.0, 1.0))
    assert spec_new.fingerprint() == spec_old.fingerprint()
    assert notes_new == [] and len(notes_old) == 1 and "noise.levels is deprecated, use noise.variances" in notes_old[0]
    both = tmp_path / "both.toml"
    both.write_text(SUITE.format(key="variances") + "levels = [[1.0, 1.0]]\n")
    with pytest.raises(InputError, match="give noise.variances only"):
        load_suite(both)
    bad = tmp_path / "bad.toml"
    bad.write_text(SUITE.format(key="variances").replace("[8.0, 1.0]", "[8.0, -1.0]"))
    with pytest.raises(InputError, match=r"noise.variances\[1\]: expected variances > 0"):
        load_suite(bad)


def test_compare_prints_the_suite_deprecation_line(tmp_path, monkeypatch, capsys):
    import dynid_env.suite as suite

    def stop(spec, *a, **k):  # the schema is what is under test, not the run
        raise InputError(f"stopped before running {spec.name!r}")

    monkeypatch.setattr(suite, "run_suite", stop)
    path = tmp_path / "old.toml"
    path.write_text(SUITE.format(key="levels"))
    assert main(["compare", str(path), "-o", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[0].startswith("dynid compare: warning: suite key noise.levels is deprecated, use noise.variances")
    assert err[1] == "dynid compare: error: stopped before running 'grammar'"


def documented_command_lines():
    """Every ``dynid ...`` line in the fenced code blocks of README.md and docs/*.md (synopses with
    ``[...]`` and printed output such as ``dynid collect: period 1/15`` left out)."""
    import shlex
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    for page in [root / "README.md", *sorted((root / "docs").glob("*.md"))]:
        fenced, pending = False, ""
        for line in page.read_text().splitlines():
            if line.lstrip().startswith("```"):
                fenced = not fenced
                continue
            text = pending + line.strip().removeprefix("$ ")
            if not fenced or not text.startswith("dynid "):
                pending = ""
                continue
            if text.endswith("\\"):
                pending = text[:-1] + " "
                continue
            pending = ""
            if "[" in text or ": " in text.split("#")[0]:  # a synopsis, or what a command printed
                continue
            words = shlex.split(text, comments=True)
            if "--help" in words:
                continue
            yield pytest.param(words[1:], id=f"{page.name}: {' '.join(words[:4])}")
    from dynid_env.cli.design import EPILOG  # the examples `dynid design --help` prints

    for line in EPILOG.splitlines():
        if line.startswith("  dynid "):
            yield pytest.param(shlex.split(line, comments=True)[1:], id=f"design --help: {line.strip()[:40]}")


@pytest.mark.parametrize("argv", list(documented_command_lines()))
def test_documented_command_lines_use_the_current_grammar(argv, capsys):
    build_parser().parse_args(argv)  # a parse error exits
    assert capsys.readouterr().err == ""  # no deprecated spelling
