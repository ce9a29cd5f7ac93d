"""The command line before Hydra: quoting hints and a resolvable `--cfg hydra -p hydra.*`."""

from __future__ import annotations

import subprocess
import sys

import pytest

from hpo_rs.command_line import QuotingError, prepare_argv


def test_an_override_the_shell_split_is_shown_quoted():
    argv = ["-m", "algo.learning_rate=tag(log,", "interval(1e-5,", "1e-3))", "env=ant"]
    with pytest.raises(QuotingError) as err:
        prepare_argv(argv)
    assert (
        "into 3 arguments; quote it as one: 'algo.learning_rate=tag(log, interval(1e-5, 1e-3))'"
        in str(err.value)
    )


def test_an_unparsable_override_names_itself_and_the_quoting_rule():
    with pytest.raises(
        QuotingError, match=r"cannot parse the override 'x=interval\(0.1, 1': .*Quote an override"
    ):
        prepare_argv(["-m", "x=interval(0.1, 1"])


def test_an_unquoted_range_on_a_search_space_key_is_refused_with_its_quoting():
    # to Hydra, an unquoted range is a sweep over the key: a dead extra dimension, the range
    # meant never read
    with pytest.raises(QuotingError) as err:
        prepare_argv(["-m", "search_space.hpo.ent_coef=interval(0.0, 0.5)"])
    assert """'search_space.hpo.ent_coef="interval(0.0, 0.5)"'""" in str(err.value)
    quoted = ["-m", 'search_space.hpo.ent_coef="interval(0.0, 0.5)"', "algo.ent_coef=0.1,0.2"]
    assert prepare_argv(quoted) == quoted  # quoted: the key's value; other sweeps are sweeps


def test_valid_command_lines_pass_unchanged_and_option_values_are_not_overrides():
    argv = ["-m", "x=interval(0.1, 1.0)", "y=1,2", "--config-name", "config", "-p", "algo"]
    assert prepare_argv(argv) == argv
    assert prepare_argv(["--cfg", "hydra"]) == ["--cfg", "hydra"]  # no package: Hydra's own
    assert prepare_argv(["--cfg", "hydra", "-p", "hydra.sweeper", "--resolve"]) == [
        "--cfg",
        "all",
        "-p",
        "hydra.sweeper",
        "--resolve",
    ]


def test_the_sweeper_config_prints_resolved():
    out = subprocess.run(
        [sys.executable, "-m", "hpo_rs", "--cfg", "hydra", "-p", "hydra.sweeper", "--resolve"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.startswith("# @package hydra.sweeper")
    assert "max: 500000" in out.stdout and "${" not in out.stdout  # the task's values, resolved


def test_overrides_on_both_sides_of_an_option_reach_hydra_together():
    argv = ["env=wipe", "algo=sac", "-m", "hydra.sweeper.dry_run=true", "-p", "hydra", "y=1"]
    assert prepare_argv(argv) == [
        "-m",
        "-p",
        "hydra",
        "env=wipe",
        "algo=sac",
        "hydra.sweeper.dry_run=true",
        "y=1",
    ]


@pytest.mark.parametrize(
    "argv",
    [
        ["--info", "plugins"],
        ["-i", "searchpath"],
        ["--info=plugins"],
        ["--info"],
        ["--info", "env=ant"],  # --info alone, then an override
    ],
)
def test_info_takes_hydras_choices_in_every_form(argv):
    assert prepare_argv(argv) == argv


def test_info_plugins_runs():
    done = subprocess.run(
        [sys.executable, "-m", "hpo_rs", "--info", "plugins"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "DEHBSweeper" in done.stdout or "hpo_rs_sweeper" in done.stdout


def test_the_console_script_is_the_same_command_line():
    from pathlib import Path

    script = Path(sys.executable).parent / "hpo-rs"
    assert script.is_file(), "the `hpo-rs` console script is installed with the package"
    done = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.startswith("hpo_rs: one RL training")
    completion = subprocess.run(
        [str(script), "-sc", "install=bash"], capture_output=True, text=True, timeout=120
    )
    assert completion.returncode == 0 and "complete" in completion.stdout
