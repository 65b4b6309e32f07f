"""The hyperparameter search (experiments.training.tune): a two-trial study of a few thousand steps."""

import pytest
import yaml


@pytest.mark.slow
def test_a_short_study_writes_its_outputs_and_starts_from_the_files_values(tmp_path):
    optuna = pytest.importorskip("optuna")
    from experiments.training.train import load_config
    from experiments.training.tune import file_values, main, resummarize

    out = tmp_path / "study"
    assert main(["--trials", "2", "--steps", "20000", "--budget-min", "5", "--out", str(out)]) == 0
    for f in ("study.db", "trials.csv", "summary.md", "best.yaml"):
        assert (out / f).is_file(), f
    study = optuna.load_study(study_name="ppo", storage=f"sqlite:///{out / 'study.db'}")
    trials = study.get_trials()
    assert len(trials) == 2
    zoo, _, _ = load_config("configs/ppo/ppo.yaml")
    assert trials[0].params == pytest.approx(file_values(zoo))  # trial 0: the shipped values
    assert trials[1].params != trials[0].params
    best = yaml.safe_load((out / "best.yaml").read_text())
    # the best: the highest final success, ties to the higher final validation return
    top = max(trials, key=lambda t: (t.value, t.user_attrs["last_validation_return"]))
    assert best["WaypointQuad-v0"]["n_epochs"] == top.params["n_epochs"]
    load_config(out / "best.yaml")  # the written file is a valid training config
    # the outputs can be rewritten from study.db alone (the study records its arguments)
    written = {f: (out / f).read_text() for f in ("summary.md", "trials.csv", "best.yaml")}
    for f in written:
        (out / f).unlink()
    resummarize(str(out))
    assert {f: (out / f).read_text() for f in written} == written
    with pytest.raises(SystemExit):  # an existing study is not replaced without --overwrite
        main(["--trials", "1", "--steps", "1000", "--out", str(out)])


@pytest.mark.slow
def test_ctrl_c_in_a_study_writes_the_finished_trials(tmp_path, monkeypatch, capsys):
    optuna = pytest.importorskip("optuna")
    from experiments.evaluation.cli import INTERRUPTED
    from experiments.training import train
    from experiments.training.tune import main

    real = train.Trainer.run
    calls = []

    def run(self):
        calls.append(1)
        if len(calls) == 2:  # Ctrl-C in the second trial
            raise KeyboardInterrupt
        return real(self)

    monkeypatch.setattr(train.Trainer, "run", run)
    out = tmp_path / "study"
    assert main(["--trials", "3", "--steps", "20000", "--budget-min", "5", "--out", str(out)]) == INTERRUPTED
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert last == f"wpmpc-tune: interrupted: the finished trials are in {out}/"
    study = optuna.load_study(study_name="ppo", storage=f"sqlite:///{out / 'study.db'}")
    assert [t.state.name for t in study.get_trials()][:1] == ["COMPLETE"] and len(calls) == 2
    for f in ("trials.csv", "summary.md", "best.yaml"):
        assert (out / f).is_file(), f


def test_the_sac_space_writes_gamma_into_the_termination_charge():
    """A SAC trial's gamma is also its reward's termination_discount (the charge stays the
    discounted bound of the critic it trains); trial 0 is the file's own values."""
    from experiments.training.train import load_config
    from experiments.training.tune import SPACES, apply, file_values

    zoo, _, _ = load_config("configs/sac/sac.yaml")
    values = file_values(zoo, "SAC")
    assert set(values) == set(SPACES["SAC"]) == {"gamma", "learning_starts"}
    z = apply(zoo, {"gamma": 0.98, "learning_starts": 2000}, "SAC")
    assert (z["gamma"], z["learning_starts"]) == (0.98, 2000)
    assert z["env_kwargs"]["reward"]["termination_discount"] == 0.98
    assert zoo["env_kwargs"]["reward"]["termination_discount"] == zoo["gamma"]  # the input is not changed
    assert apply(zoo, values, "SAC") == zoo
