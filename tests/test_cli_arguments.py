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
