"""Validation of input tables: every error names the file, the row and the column."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from helpers_tidy import run_analysis, tidy_rows

from analysis.io import (
    read_evaluations,
    read_incumbents,
    read_landscape,
    read_published_evaluations,
)
from analysis.schema import InputTableError


def _write(tmp_path, df, name="evaluations.csv"):
    path = tmp_path / name
    df.to_csv(path, index=False)
    return path


def _table():
    return tidy_rows(
        {("base", "base"): [[270.0, 280.0]], ("dehb", "dehb"): [[230.0, 240.0], [250.0, 260.0]]}
    )


def test_a_valid_table_round_trips(tmp_path):
    df = read_evaluations(_write(tmp_path, _table()))
    assert len(df) == 6
    assert df["optimisation_seed"].isna().sum() == 2  # the baseline's
    assert read_evaluations(tmp_path).equals(df)  # a folder holding evaluations.csv


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (
            lambda d: d.drop(columns="o_goal_mean"),
            r"evaluations.csv, column `o_goal_mean`: missing column",
        ),
        (
            lambda d: d.assign(o_goal_std=["x", *d["o_goal_std"][1:]]),
            r"evaluations.csv, line 2, column `o_goal_std`: not a number: 'x'",
        ),
        (
            lambda d: d.assign(rpo=[*d["rpo"][:3], "grid", *d["rpo"][4:]]),
            r"line 5, column `rpo`: unknown value 'grid'; allowed: base, dehb, rs",
        ),
        (
            lambda d: (
                d.assign(hpo=["dehb", *d["hpo"][1:]], rpo=["rs", *d["rpo"][1:]])
                .assign(optimisation_seed=[1, *d["optimisation_seed"][1:]])
                .assign(hpo=["base", *d["hpo"][1:]], rpo=["rs", *d["rpo"][1:]])
            ),
            r"line 2, column `rpo`: unknown experiment base/rs",
        ),
        (lambda d: d.iloc[0:0], r"column `environment`: the table has no rows"),
        (
            lambda d: d.assign(optimisation_seed=[3, *d["optimisation_seed"][1:]]),
            r"line 2, column `optimisation_seed`: baseline",
        ),
        (
            lambda d: d.assign(direction=["maximize", *d["direction"][1:]]),
            r"column `direction`: environment 'lunar' has more than one",
        ),
        (
            lambda d: d.assign(objective=[*d["objective"][:-1], "pareto"]),
            r"line 7, column `objective`: unknown value 'pareto'",
        ),
    ],
)
def test_malformed_tables_are_clear_errors(tmp_path, mutate, message):
    with pytest.raises(InputTableError, match=message):
        read_evaluations(_write(tmp_path, mutate(_table())))


REQUIRED_NUMERIC = (
    "o_goal_mean",
    "o_goal_std",
    "default_return_mean",
    "default_return_std",
    "evaluation_seed",
)


@pytest.mark.parametrize("column", REQUIRED_NUMERIC)
@pytest.mark.parametrize(
    ("bad", "problem"),
    [("", "not a number"), ("nan", "not a number"), ("inf", "not a finite number"),
     ("-inf", "not a finite number"), ("ten", "not a number: 'ten'")],
    ids=["empty", "nan", "inf", "-inf", "text"],
)  # fmt: skip
def test_a_bad_value_in_a_required_numeric_column_is_refused_naming_it(
    tmp_path, column, bad, problem
):
    table = _table().astype({column: object})
    table.loc[3, column] = bad
    path = tmp_path / "evaluations.csv"
    table.to_csv(path, index=False, na_rep="")
    with pytest.raises(InputTableError, match=rf"line 5, column `{column}`: {problem}"):
        read_evaluations(path)


def test_a_repeated_evaluation_training_is_refused_naming_its_lines(tmp_path):
    table = _table()
    repeated = pd.concat([table, table.iloc[[3]]], ignore_index=True)  # line 5 again, line 8
    with pytest.raises(InputTableError) as refused:
        read_evaluations(_write(tmp_path, repeated))
    assert str(refused.value).endswith(
        "evaluations.csv, column `evaluation_seed`: lines 5, 8 are the same evaluation training "
        "(environment=lunar, algorithm=ppo, objective=single, hpo=dehb, rpo=dehb, "
        "optimisation_seed=1, evaluation_seed=12): one row per (cell, optimisation seed, "
        "evaluation seed); drop the duplicates"
    )
    baseline = pd.concat([table, table.iloc[[0]]], ignore_index=True)  # no optimisation seed
    with pytest.raises(InputTableError, match=r"lines 2, 8 are the same evaluation training"):
        read_evaluations(_write(tmp_path, baseline))


@pytest.mark.parametrize("column", ["o_goal_std", "default_return_std"])
def test_a_negative_std_is_refused_in_our_tables(tmp_path, column):
    table = _table()
    table.loc[2, column] = -1.5
    with pytest.raises(InputTableError, match=rf"line 4, column `{column}`: a negative standard"):
        read_evaluations(_write(tmp_path, table))


PUBLISHED_HEADER = (
    "algorithm,suite,environment,single_obj,hpo,rpo,optimisation_seed,evaluation_seed,"
    "final_mean_return,final_std_return,def_rew_mean_return,def_rew_std_return,config\n"
)


def test_published_adapter_maps_and_keeps_every_row(tmp_path):
    path = tmp_path / "published.csv"
    path.write_text(
        PUBLISHED_HEADER
        + "ppo,gym,lunar,True,base,base,,11,270.5,10.0,150.0,-3.0,\"{'lr': 0.1, 'gamma': 0.99}\"\n"
        + "ppo,gym,lunar,False,base,base,,11,270.5,10.0,150.0,-3.0,\"{'lr': 0.1}\"\n"
        + "sac,brax,ant,True,dehb,rs,2,12,8000.0,20.0,7000.0,30.0,\"{'w': [1, 2]}\"\n"
    )
    df = read_published_evaluations(path)
    assert list(df["objective"]) == ["single", "multi", "single"]
    assert list(df["direction"]) == ["minimize", "minimize", "maximize"]
    assert df["default_return_std"].iloc[0] == -3.0  # kept as given
    assert df["config_json"].iloc[2] == '{"w": [1, 2]}'
    assert read_evaluations(path).equals(df)  # detected by its columns


@pytest.mark.parametrize(
    ("line", "message"),
    [
        (
            'ppo,gym,mars,True,base,base,,11,1,1,1,1,"{}"\n',
            r"line 2, column `environment`: unknown label 'mars'",
        ),
        (
            "ppo,gym,lunar,True,base,base,,11,1,1,1,1,\"{'a': __import__('os')}\"\n",
            r"line 2, column `config`: not a Python literal",
        ),
        (
            'ppo,gym,lunar,Maybe,base,base,,11,1,1,1,1,"{}"\n',
            r"line 2, column `single_obj`: expected True or False",
        ),
    ],
)
def test_published_adapter_errors(tmp_path, line, message):
    path = tmp_path / "published.csv"
    path.write_text(PUBLISHED_HEADER + line)
    with pytest.raises(InputTableError, match=message):
        read_published_evaluations(path)


def test_incumbents_are_read_by_position_and_signs_fixed(tmp_path):
    path = tmp_path / "inc.csv"
    header = "algorithm,suite,environment,single_obj,hpo_x,rpo,rpo,optimisation_seed,hpo_y,rpo,rpo,final_config,incumbent_performance\n"
    path.write_text(
        header
        + 'ppo,gym,lunar,True,dehb,dehb,dehb,1,dehb,dehb,dehb,"{}","[-1000, -400, -250]"\n'
        + 'ppo,brax,ant,False,dehb,dehb,dehb,2,dehb,dehb,dehb,"{}","[-100, -2000, -3000]"\n'
        + 'ppo,brax,ant,False,dehb,dehb,dehb,3,dehb,dehb,dehb,"{}","[100, 2000, 2000]"\n'
    )
    inc = read_incumbents(path)
    lunar = inc[inc["environment"] == "lunar"]["incumbent_value"].tolist()
    assert lunar == [1000.0, 400.0, 250.0]  # landing times, minimised
    ant2 = inc[(inc["environment"] == "ant") & (inc["optimisation_seed"] == 2)]
    assert (
        ant2["incumbent_value"].tolist() == [100.0, 2000.0, 3000.0] and ant2["sign_corrected"].all()
    )
    ant3 = inc[(inc["environment"] == "ant") & (inc["optimisation_seed"] == 3)]
    assert not ant3["sign_corrected"].any()


def test_landscape_reader(tmp_path):
    path = tmp_path / "gamma_distance-weight.csv"
    path.write_text(
        'gamma,distance_rew_weight,final_mean_return\n0.01,1.0,"[200.0, 300.0]"\n0.1,2.0,"[1000, 900]"\n'
    )
    grid = read_landscape(path)
    assert len(grid) == 4 and set(grid["hyperparameter"]) == {"gamma"}
    assert grid.loc[grid["hp_value"] == 0.1, "o_goal"].tolist() == [1000.0, 900.0]
    bad = tmp_path / "bad.csv"
    bad.write_text("gamma,w,values\n0.1,1,2\n")
    with pytest.raises(InputTableError, match=r"bad\.csv, column `final_mean_return`"):
        read_landscape(bad)
    ours = tmp_path / "ours.csv"  # launchers.landscape's long rows
    ours.write_text(
        "hyperparameter,weight,hp_value,weight_value,seed,o_goal\n"
        "gamma,distance,0.01,1.0,5,200.0\ngamma,distance,0.01,1.0,6,300.0\n"
    )
    long = read_landscape(ours)
    assert long["seed"].tolist() == [5, 6] and long["o_goal"].tolist() == [200.0, 300.0]
    ours.write_text("hyperparameter,weight,hp_value,weight_value,seed,o_goal\ngamma,d,x,1,5,2\n")
    with pytest.raises(InputTableError, match=r"ours\.csv, line 2, column `hp_value`"):
        read_landscape(ours)


def test_missing_input_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"neither evaluations\.csv"):
        read_evaluations(tmp_path)


def test_the_scaling_column_is_kept_checked_and_feeds_table_4(tmp_path):
    from analysis.schema import Source, validate
    from analysis.tables import scaling_table

    explicit = tidy_rows({("dehb", "dehb"): [[10.0, 30.0], [20.0, 40.0]]}).assign(
        scaling="explicit"
    )
    implicit = tidy_rows({("dehb", "dehb"): [[1.0, 3.0], [5.0, 9.0]]}).assign(scaling="implicit")
    df = validate(pd.concat([explicit, implicit], ignore_index=True), Source("literal"))
    assert list(df["scaling"]) == ["explicit"] * 4 + ["implicit"] * 4
    row = scaling_table(df).iloc[0]
    # median over runs of each run's median: explicit (20, 30) -> 25, implicit (2, 7) -> 4.5
    assert (row["explicit_median"], row["implicit_median"]) == (25.0, 4.5)
    # with the LME test of the main table: a real difference is significant, none is not
    rng = np.random.default_rng(0)
    runs = lambda mu: [list(mu + rng.normal(0, 5, 10)) for _ in range(5)]  # noqa: E731
    far = pd.concat(
        [
            tidy_rows({("dehb", "dehb"): runs(300.0)}).assign(scaling="explicit"),
            tidy_rows({("dehb", "dehb"): runs(200.0)}).assign(scaling="implicit"),
        ]
    )
    assert scaling_table(validate(far, Source("far"))).iloc[0]["significant"]
    near = pd.concat(
        [
            tidy_rows({("dehb", "dehb"): runs(300.0)}).assign(scaling="explicit"),
            tidy_rows({("dehb", "dehb"): runs(300.0)}).assign(scaling="implicit"),
        ]
    )
    assert not scaling_table(validate(near, Source("near"))).iloc[0]["significant"]
    # the main tables take the explicit runs only; Table 4 is written beside them
    from analysis.cli import write_tables

    both = pd.concat([far, tidy_rows({("base", "base"): runs(250.0)})])
    both.to_csv(tmp_path / "both.csv", index=False)
    write_tables(tmp_path / "both.csv", tmp_path / "t", "run", 0, 20, 0)
    perf = pd.read_csv(tmp_path / "t" / "task_performance.csv")
    combined = perf[(perf["hpo"] == "dehb") & (perf["rpo"] == "dehb")].iloc[0]
    assert combined["n_evaluations"] == 50 and abs(combined["median"] - 300) < 5
    table4 = pd.read_csv(tmp_path / "t" / "scaling.csv")
    assert list(table4[["hpo", "rpo"]].itertuples(index=False, name=None)) == [("dehb", "dehb")]
    bad = explicit.assign(scaling=["explicit", "explicit", "implict", "explicit"])
    with pytest.raises(InputTableError, match=r"literal, line 4, column `scaling`: unknown value"):
        validate(bad, Source("literal"))
    assert "scaling" not in validate(tidy_rows({("base", "base"): [[1.0]]}), Source("x")).columns


HEADER = (
    "environment,algorithm,objective,hpo,rpo,direction,optimisation_seed,evaluation_seed,"
    "o_goal_mean,o_goal_std,default_return_mean,default_return_std\n"
)


@pytest.mark.parametrize(
    ("content", "message"),
    [
        (b"", r"bad\.csv: the file is empty \(no header line\)"),
        (b"\x89PNG\r\n\x1a\n\x00\xff\xfe", r"bad\.csv: not a text CSV \(byte \d+ is not UTF-8\)"),
        (
            (HEADER + "lunar,ppo,single,base,base,minimize,,1,inf,1,1,1\n").encode(),
            r"bad\.csv, line 2, column `o_goal_mean`: not a finite number: inf",
        ),
        (
            (HEADER + "lunar,ppo,single,base,base,minimize,,1.5,3,1,1,1\n").encode(),
            r"bad\.csv, line 2, column `evaluation_seed`: not an integer: 1.5",
        ),
    ],
    ids=["empty", "binary", "inf", "fractional-seed"],
)
def test_a_malformed_input_is_one_line_naming_file_line_and_column(tmp_path, content, message):
    bad = tmp_path / "bad.csv"
    bad.write_bytes(content)
    with pytest.raises(InputTableError, match=message):
        read_evaluations(bad)
    out = run_analysis("tables", "--input", str(bad), "--out", str(tmp_path / "t"))
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1, out.stderr
    assert out.stderr.startswith("error: ") and "Traceback" not in out.stderr


def test_out_pointing_at_a_file_is_refused_before_reading(tmp_path):
    (tmp_path / "afile").write_text("x")
    out = run_analysis("tables", "--input", str(tmp_path), "--out", str(tmp_path / "afile"))
    assert out.returncode == 2 and "is a file; give a folder" in out.stderr


def test_our_configs_show_in_the_papers_units():
    from analysis.configurations import display_configuration

    ours = {
        "algo": {"learning_rate": 3e-4, "one_minus_gamma": 0.05, "tau": 0.005, "batch_size": 512},
        "env": {
            "reward": {
                "weights": {"forward": 2.0, "ctrl": 0.1},
                "scale": 5.0,
                "scale_range": [0, 10],
            }
        },
    }
    assert display_configuration(ours) == {
        "learning rate": 3e-4,
        "gamma": 0.95,
        "batch size": 512.0,
        "tau": 0.005,
        "forward": 2.0,
        "ctrl": 0.1,
        "alpha": 5.0,
    }
    lunar = {
        "algo": {"one_minus_gamma": 0.001},
        "env": {"reward": {"weights": {"distance": 1.0}, "scale": 1.0}},
    }
    assert display_configuration(lunar) == {"gamma": 0.999, "distance": 1.0}  # no alpha
    published = {"model_kwargs": {"gamma": 0.03579}, "reward_shape": {"angle_rew_weight": 0.5}}
    assert display_configuration(published) == {"gamma": pytest.approx(0.96421), "tilt": 0.5}


def test_environments_the_paper_does_not_know_sort_after_its_own_by_name():
    import pandas as pd

    from analysis.tables import environment_order

    names = pd.Series(["walker2d_v5", "wipe", "hopper", "lunar", "ant", "hopper", "humanoid"])
    names.name = "environment"
    ordered = names.iloc[environment_order(names).argsort(kind="stable")].tolist()
    assert ordered == ["lunar", "ant", "humanoid", "wipe", "hopper", "hopper", "walker2d_v5"]


@pytest.mark.parametrize("column", ["environment", "hpo", "direction"])
def test_an_empty_label_is_refused_naming_its_line_and_column(tmp_path, column):
    table = _table()
    table[column] = table[column].astype(object)
    table.loc[[2, 3], column] = None
    with pytest.raises(InputTableError) as refused:
        read_evaluations(_write(tmp_path, table))
    assert str(refused.value).endswith(f"evaluations.csv, line 4, column `{column}`: empty value")


def test_an_unknown_experiment_names_the_first_line_that_has_it(tmp_path):
    table = _table()
    table.loc[3, ["hpo", "rpo"]] = ["base", "rs"]  # each value allowed, the pair is not
    with pytest.raises(InputTableError) as refused:
        read_evaluations(_write(tmp_path, table))
    assert "line 5, column `rpo`: unknown experiment base/rs; allowed: base/base, " in str(
        refused.value
    )


def test_the_seeds_read_back_as_integers_with_the_baselines_empty(tmp_path):
    df = read_evaluations(_write(tmp_path, _table()))
    assert str(df["optimisation_seed"].dtype) == "Int64" == str(df["evaluation_seed"].dtype)
    assert df["optimisation_seed"].isna().tolist() == [True, True, False, False, False, False]


def test_a_zero_or_small_std_is_a_valid_spread(tmp_path):
    table = _table()
    table.loc[[0, 1], "o_goal_std"] = [0.0, 0.5]
    df = read_evaluations(_write(tmp_path, table))
    assert df["o_goal_std"].tolist()[:2] == [0.0, 0.5]


def test_a_fractional_optimisation_seed_is_refused(tmp_path):
    table = _table()
    table["optimisation_seed"] = table["optimisation_seed"].astype(object)
    table.loc[3, "optimisation_seed"] = 1.5
    with pytest.raises(InputTableError, match=r"line 5, column `optimisation_seed`"):
        read_evaluations(_write(tmp_path, table))


def test_an_environment_with_two_directions_is_named(tmp_path):
    other = tidy_rows({("dehb", "dehb"): [[1.0], [2.0]]}, environment="wipe")  # after lunar
    other.loc[1, "direction"] = "maximize"
    with pytest.raises(InputTableError, match=r"environment 'wipe' has more than one direction"):
        read_evaluations(_write(tmp_path, pd.concat([_table(), other], ignore_index=True)))


def test_a_read_table_has_its_columns_and_a_fresh_index(tmp_path):
    from analysis.schema import ALL_COLUMNS

    table = _table().assign(scaling=["explicit", "", None, "implicit", "explicit", "implicit"])
    df = read_evaluations(_write(tmp_path, table))
    assert list(df.columns) == [*ALL_COLUMNS, "scaling"] and list(df.index) == list(range(6))
    assert df["scaling"].isna().tolist() == [False, True, True, False, False, False]
    assert (df["config_json"] == "").all() and (df["policy"] == "").all()


def test_of_two_repeated_trainings_the_first_is_named_even_where_other_columns_differ(tmp_path):
    table = _table()
    again = table.iloc[[3, 5]].assign(o_goal_mean=[1.0, 2.0])  # same keys, other values
    repeated = pd.concat([table, again], ignore_index=True)  # lines 5 and 7 again: 8 and 9
    with pytest.raises(InputTableError, match=r"lines 5, 8 are the same evaluation training"):
        read_evaluations(_write(tmp_path, repeated))


@pytest.mark.parametrize(("column", "bad"), [("hpo", "bohb"), ("direction", "up")])
def test_an_unknown_label_names_the_file_and_line(tmp_path, column, bad):
    table = _table().astype({column: object})
    table.loc[2, column] = bad
    path = _write(tmp_path, table)
    with pytest.raises(InputTableError, match=rf"^{path}, line 4, column `{column}`: unknown"):
        read_evaluations(path)


def test_an_empty_scaling_cell_is_no_scaling_and_a_bad_one_is_named(tmp_path):
    from analysis.schema import Source, validate

    table = _table().assign(scaling=["", "explicit", "", "implicit", "", "explicit"])
    assert validate(table, Source("literal"))["scaling"].isna().tolist() == [
        True, False, True, False, True, False
    ]  # fmt: skip
    with pytest.raises(InputTableError, match=r"line 3, column `scaling`: unknown value 'scaled'"):
        validate(table.assign(scaling=["", "scaled", *[""] * 4]), Source("literal"))
