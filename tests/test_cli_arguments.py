"""Command-line argument handling shared by every subcommand."""

import json
import subprocess

from planning.cli import join_negative_lists


def test_a_comma_list_starting_negative_is_joined_to_its_flag():
    argv = ["workspace", "ur5e", "--base", "-2,0,1", "--approach", "-1,0,0", "--seed", "-3"]
    assert join_negative_lists(argv) == [
        "workspace",
        "ur5e",
        "--base=-2,0,1",
        "--approach=-1,0,0",
        "--seed",
        "-3",
    ]


def test_values_that_are_not_negative_lists_are_left_alone():
    argv = ["fk", "ur5e", "0", "-1.57", "0", "0", "0", "0", "--base=-2,0,1", "--to", "1,-2"]
    assert join_negative_lists(argv) == argv


def test_negative_list_value_reaches_the_command(tmp_path):
    # Plain argparse reads "-2,0,1" after --base as an unknown flag ("expected one argument").
    out = tmp_path / "ws"
    run = subprocess.run(
        ["harvest-arm", "workspace", "ur5e", "--samples", "1000", "--base", "-2,0,1",
         "--no-plots", "--json", "--out", str(out)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert run.returncode == 0, run.stderr
    report = json.loads(run.stdout)
    assert report["arms"][0]["coverage"]["base"]["xyz_m"] == [-2.0, 0.0, 1.0]


# ----------------------------------------------------------------- errors never end in a traceback


def test_an_unexpected_exception_is_one_line_with_exit_1(monkeypatch, capsys):
    import planning.commands.kinematics as kinematics
    from planning.cli import run as cli_run

    def broken(args):
        raise ValueError("boom\nsecond line")

    monkeypatch.setattr(kinematics, "run_arms", broken)
    assert cli_run(["arms"]) == 1
    err = capsys.readouterr().err
    assert err == (
        "error: internal error in arms: ValueError: boom second line "
        "(run with -v for the traceback)\n"
    )


def test_an_os_error_on_a_user_path_exits_2_naming_the_path(monkeypatch, capsys):
    import planning.commands.kinematics as kinematics
    from planning.cli import run as cli_run

    def unwritable(args):
        raise PermissionError(13, "Permission denied", "/data/out.json")

    monkeypatch.setattr(kinematics, "run_arms", unwritable)
    assert cli_run(["arms"]) == 2
    assert capsys.readouterr().err == "error: /data/out.json: Permission denied\n"


def cli(*args, cwd=None):
    return subprocess.run(
        ["harvest-arm", *args], capture_output=True, text=True, timeout=120, cwd=cwd
    )


def test_unwritable_outputs_are_refused_before_any_work(tmp_path):
    blocker = tmp_path / "blocker.txt"
    blocker.write_text("a file, not a folder\n")
    samples = tmp_path / "samples.json"
    samples.write_text(json.dumps({"mount": "eye_in_hand", "samples": []}))
    traj = tmp_path / "move.json"
    traj.write_text(json.dumps({"t": [0.0, 1.0], "q": [[0.0] * 6, [0.0] * 6]}))
    move = ["trajectory", "ur5e", "--from", "0,0,0,0,0,0", "--to", "1,1,1,1,1,1",
            "--profile", "quintic"]  # fmt: skip
    under_file = f"a path whose parent '{blocker}' is a folder"
    folder = "a file path (this is a folder)"
    cases = [
        (["urdf", "ur5e", "-o", "@"], "--out", "x.urdf"),
        ([*move, "--out", "@"], "--out", "t.json"),
        ([*move, "--out", str(tmp_path / "t.json"), "--plot", "@"], "--plot", "t.png"),
        # the input files are bad too: the output is checked first, before any work
        (["calibrate", str(samples), "--out", "@"], "--out", "cal.json"),
        (["locate", str(samples), "--out", "@"], "--out", "targets.json"),
        (["execute", str(traj), "--log", "@"], "--log", "run.csv"),
        (["execute", str(traj), "--plot", "@"], "--plot", "run.png"),
        (
            ["bench", "trajectory", "--repeats", "1", "--paths", "1", "--out", "@"],
            "--out",
            "b.json",
        ),
        (["bench", "kinematics", "--quick", "--out", "@"], "--out", "b.json"),
        (["bench", "handeye", "--trials", "1", "--out", "@"], "--out", "b.json"),
        (["bench", "controller", "--seconds", "0.1", "--out", "@"], "--out", "b.json"),
        (["bench", "workspace", "--sizes", "1000", "--out", "@"], "--out", "b.json"),
    ]
    for args, flag, name in cases:
        bad = str(blocker / name)
        done = cli(*[bad if a == "@" else a for a in args])
        assert done.returncode == 2, (args, done.stderr)
        assert done.stderr == f"error: {flag}: got {bad!r}, expected {under_file}\n"
        if args[0] in ("urdf", "locate", "execute") and flag != "--plot":  # nor is a folder
            done = cli(*[str(tmp_path) if a == "@" else a for a in args])
            assert done.stderr == f"error: {flag}: got {str(tmp_path)!r}, expected {folder}\n"
    assert not (tmp_path / "t.json").exists()  # refused before the trajectory was written


def test_usage_errors_name_the_command_once():
    # before: "harvest-arm harvest-arm: argument COMMAND: invalid choice: 'bogus' ..."
    done = cli("bogus")
    assert done.returncode == 2
    assert done.stderr.startswith("harvest-arm: argument COMMAND: invalid choice: 'bogus'")
    done = cli("bench", "trajectory", "--repeats", "x")
    assert done.returncode == 2
    assert (
        done.stderr == "harvest-arm bench trajectory: argument --repeats: invalid int value: 'x'\n"
    )
