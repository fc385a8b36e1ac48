"""Bad input: one line on stderr naming the bad value, exit code 2, no traceback."""

import subprocess
import sys

import pytest

from mrher.cli import main

BAD = [
    (["train", "--algo", "nope"], "nope"),
    (["train", "--env", "FetchJump"], "FetchJump"),
    (["train", "--epochs", "0"], "--epochs"),
    (["train", "--epochs", "-3"], "-3"),
    (["train", "--batch-size", "0"], "--batch-size"),
    (["train", "--batch-size", "many"], "many"),
    (["train", "--no-such-key", "1"], "--no-such-key"),
    (["train", "--gamma", "abc"], "abc"),
    (["train", "--relabel", "past"], "past"),
    (["train", "--relabel-ratio", "1.5"], "1.5"),
    (["train", "--algo", "rher", "--env", "FetchReach"], "FetchReach"),
    (["train", "--resume", "/nonexistent/run"], "/nonexistent/run"),
    (["eval", "/nonexistent/run"], "/nonexistent/run"),
    (["frobnicate"], "frobnicate"),
    ([], "command"),
]


@pytest.mark.parametrize("argv,named", BAD)
def test_bad_input_is_one_line_exit_2(argv, named, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("mrher: error:")
    assert len(err.splitlines()) == 1
    assert named in err


def test_unknown_env_lists_valid_names(capsys):
    main(["train", "--env", "FetchJump"])
    err = capsys.readouterr().err
    for name in ("FetchReach", "FetchPush", "FetchPickAndPlace"):
        assert name in err


def test_console_script_exit_code_and_no_traceback():
    p = subprocess.run([sys.executable, "-m", "mrher.cli", "train", "--epochs", "zero"],
                       capture_output=True, text=True)
    assert p.returncode == 2
    assert "Traceback" not in p.stderr and "zero" in p.stderr


def test_a_closed_output_pipe_ends_quietly(tmp_path):
    # as `mrher sweep multi --dry-run | head -1`, with the reader gone before the first line
    p = subprocess.Popen([sys.executable, "-m", "mrher.cli", "sweep", "fig3", "--dry-run",
                          "--root", str(tmp_path)], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    p.stdout.close()
    err = p.stderr.read()
    assert p.wait() == 1
    assert err == ""


def test_help_lists_every_hyperparameter(capsys):
    with pytest.raises(SystemExit):
        main(["train", "--help"])
    out = capsys.readouterr().out
    for flag in ("--batch-size", "--relabel-ratio", "--rollout-steps", "--model-ensemble"):
        assert flag in out
