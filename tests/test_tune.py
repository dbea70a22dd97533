"""redres tune (redres_studies.tune) and tuned campaigns (redres campaign --params)."""

import json

import pandas as pd
import pytest

from redres.errors import InputError, RedresError, StoreError
from redres.resolver import get_resolver_class
from redres.tunables import check_values
from redres_studies.campaign import dask_client, run_campaign
from redres_studies.campaign.tuned import read_params
from redres_studies.tune import run_tune, tuner
from redres_studies.tune.objective import SUCCESS_WEIGHT, score

#: The small tune of the issue: 2 methods × 3 trials × 2 training seeds × 1 s.
TUNE = dict(methods=["sns", "vjwln"], seeds=2, duration=1.0, trials=3)


@pytest.fixture(scope="module")
def client():
    with dask_client(workers=1) as c:
        yield c


@pytest.fixture(scope="module")
def tuned(client, tmp_path_factory):
    return run_tune(tmp_path_factory.mktemp("tune") / "a", client=client, **TUNE)


def test_two_tunes_with_the_same_arguments_write_the_same_parameter_file(tuned, client, tmp_path):
    again = run_tune(tmp_path / "b", client=client, **TUNE)
    text = (tuned.out / "params.json").read_bytes()
    assert (again.out / "params.json").read_bytes() == text
    doc = json.loads(text)
    assert doc["training_seeds"] == [0, 1] and doc["trials"] == 3 and doc["sampler"] == {"name": "TPESampler",
                                                                                           "seed": 0}
    for method, families in doc["params"].items():
        assert set(families) == {"case1"}
        check_values(get_resolver_class(doc["resolvers"][method]), families["case1"], method)  # inside the ranges
    # nothing of the machine, the directory or the time
    assert str(tmp_path) not in text.decode() and "argv" not in doc and "started" not in text.decode()
    assert len(tuned.trials) == 6 and tuned.computed == 6 and tuned.replayed == 0
    assert tuned.trials.groupby("method")["trial"].nunique().tolist() == [3, 3]  # the same budget each


def test_the_parameter_file_does_not_depend_on_the_number_of_workers(tuned, tmp_path):
    with dask_client(workers=2) as two:  # the module's client has one
        again = run_tune(tmp_path / "w2", client=two, **TUNE)
    assert (again.out / "params.json").read_bytes() == (tuned.out / "params.json").read_bytes()


def test_the_best_trial_is_the_smallest_objective(tuned):
    doc = tuned.params
    for (method, family), g in tuned.trials.groupby(["method", "family"]):
        best = g.sort_values(["objective", "trial"]).iloc[0]
        assert doc["best"][method][family]["trial"] == best["trial"]
        assert doc["params"][method][family] == json.loads(best["params"])


def test_a_resumed_tune_computes_no_trial_twice(tuned, client, tmp_path, monkeypatch):
    out = tmp_path / "r"
    first = run_tune(out, client=client, **{**TUNE, "trials": 2})
    assert (first.computed, first.replayed) == (4, 0)
    second = run_tune(out, client=client, **TUNE)  # one more trial each: the stored ones are replayed
    assert (second.computed, second.replayed) == (2, 4)
    assert (out / "params.json").read_bytes() == (tuned.out / "params.json").read_bytes()
    runs = pd.read_parquet(out / "runs" / "case1" / "runs.parquet")
    sessions = json.loads((out / "runs" / "case1" / "campaign.json").read_text())["sessions"]
    assert len(runs) == 12 and sum(s["computed"] for s in sessions) == 12  # each run once

    def refuse(*args, **kwargs):
        raise AssertionError("a stored trial was computed again")

    monkeypatch.setattr(tuner, "run_campaign", refuse)
    third = run_tune(out, client=client, **TUNE)
    assert (third.computed, third.replayed) == (0, 6)


def test_stored_trials_the_sampler_does_not_draw_again_are_refused(tuned, client, tmp_path):
    out = tmp_path / "x"
    run_tune(out, client=client, **{**TUNE, "trials": 1, "methods": ["sns"]})
    trials = pd.read_parquet(out / "trials.parquet")
    trials["params"] = json.dumps({"kd": 7.0, "kp": 15.0, "max_acceleration": 10.0, "null_damping": 0.0})
    trials.to_parquet(out / "trials.parquet", index=False)
    with pytest.raises(StoreError, match="trial 0 of sns on case1 was drawn as"):
        run_tune(out, client=client, **{**TUNE, "trials": 1, "methods": ["sns"]})
    with pytest.raises(InputError, match="other settings"):
        run_tune(out, client=client, **{**TUNE, "trials": 1, "methods": ["sns"], "duration": 0.5})


@pytest.mark.parametrize("kwargs, match", [
    ({"trials": 0}, "trials must be an integer ≥ 1"),
    ({"batch": 1.5}, "batch must be an integer ≥ 1"),
    ({"methods": ["nope"]}, "nope"),
    ({"families": ["nope"]}, "nope"),
    ({"seeds": 2000}, "at most 1000"),
    ({"duration": -1.0}, "positive number of seconds"),
])
def test_bad_tune_arguments_are_refused_before_anything_is_written(tmp_path, kwargs, match):
    with pytest.raises(RedresError, match=match):
        run_tune(tmp_path / "t", **{**TUNE, **kwargs})
    assert not (tmp_path / "t").exists()


def test_the_objective_is_lexicographic():
    def runs(outcomes, iae):
        return pd.DataFrame({"status": "completed", "satisfied": outcomes, "iae": iae})

    worse_rate = score(runs([True, False], [1e-9, 1.0]))  # 1/2 succeed, tiny IAE
    better_rate = score(runs([True, True], [1e3, 1e3]))  # all succeed, huge IAE
    assert better_rate["objective"] < worse_rate["objective"]
    assert score(runs([True, True], [1e-3, 1e-3]))["objective"] < better_rate["objective"]
    nothing = score(runs([False, False], [1.0, 1.0]))
    assert nothing["objective"] == SUCCESS_WEIGHT + 1.0 and nothing["success_rate"] == 0.0


def test_a_tuned_campaign_compares_default_and_tuned_on_held_out_seeds(tuned, client, tmp_path):
    params = tuned.out / "params.json"
    result = run_campaign(tmp_path / "c", seeds="10:12", params=params, duration=1.0, client=client,
                          fragile_seeds=0)
    runs = result.runs
    assert sorted(runs["method"].unique()) == ["sns", "sns@tuned", "vjwln", "vjwln@tuned"]
    doc = json.loads(params.read_text())
    for method in ("sns", "vjwln"):
        assert set(runs.loc[runs["method"] == method, "params"]) == {"{}"}
        assert set(runs.loc[runs["method"] == f"{method}@tuned", "params"]) == {
            json.dumps(doc["params"][method]["case1"], sort_keys=True)}
    tuned_csv = pd.read_csv(tmp_path / "c" / "tuned.csv")
    assert tuned_csv[["method_a", "method_b"]].values.tolist() == [["sns", "sns@tuned"], ["vjwln", "vjwln@tuned"]]
    assert tuned_csv["n_pairs"].tolist() == [2, 2]
    sensitivity = pd.read_csv(tmp_path / "c" / "sensitivity.csv")
    assert sensitivity["trials"].tolist() == [3, 3]
    text = (tmp_path / "c" / "CAMPAIGN.md").read_text()
    assert "## Default vs tuned (held-out seeds)" in text
    assert "Budget: 3 trials per method and family (case1)" in text
    assert "Every method got the same number of trials." in text


def test_a_training_seed_among_the_test_seeds_is_refused(tuned, tmp_path, capsys):
    from redres.cli import main

    params = str(tuned.out / "params.json")
    with pytest.raises(InputError, match=r"2 are among them \(0, 1\)"):
        run_campaign(tmp_path / "c", seeds=3, params=params)
    assert main(["campaign", "--params", params, "--seeds", "2", "--out", str(tmp_path / "d")]) == 2
    assert "0, 1" in capsys.readouterr().err
    assert not (tmp_path / "c").exists() and not (tmp_path / "d").exists()


def test_tuned_values_outside_their_ranges_are_refused(tuned, tmp_path):
    doc = json.loads((tuned.out / "params.json").read_text())
    doc["params"]["sns"]["case1"]["kp"] = 1000.0
    bad = tmp_path / "params.json"
    bad.write_text(json.dumps(doc))
    with pytest.raises(InputError, match=r"sns, family case1: kp = 1000.0 is outside its declared range"):
        read_params(bad)
    doc["params"]["sns"]["case1"] = {"rank_tol": 1e-3}
    bad.write_text(json.dumps(doc))
    with pytest.raises(InputError, match="not tunables"):
        run_campaign(tmp_path / "c", seeds="10:12", params=bad)


def test_the_command_refuses_bad_input_with_status_2(tmp_path, capsys):
    from redres.cli import main

    assert main(["tune", "--trials", "0", "--out", str(tmp_path / "t")]) == 2
    assert "trials must be an integer ≥ 1, got 0" in capsys.readouterr().err
    assert main(["tune", "--workers", "1", "--scheduler", "tcp://127.0.0.1:1", "--out", str(tmp_path / "t")]) == 2
    assert not (tmp_path / "t").exists()


def test_a_directory_another_tune_writes_into_is_refused(tmp_path):
    import os

    out = tmp_path / "t"
    out.mkdir()
    (out / ".tune.lock").write_text(str(os.getppid()))  # a live process other than this one
    with pytest.raises(InputError, match=rf"another tune \(process {os.getppid()}\)"):
        run_tune(out, **TUNE)
    assert not (out / "trials.parquet").exists()
