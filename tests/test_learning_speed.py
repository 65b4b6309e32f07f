"""experiments.training.learning_speed: the learning-speed marks read from a run's progress.csv."""

from pathlib import Path

import pytest

from wpmpc_gym.config import ConfigError


def _progress(path: Path, rows: list[tuple], std: bool = True) -> None:
    import csv

    head = ["env_steps", "wall_min", "success", "collided", "all_waypoints", "return",
            "curriculum_stage", "checkpoint"] + (["policy_std"] if std else [])
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(head)
        for steps, wall, succ, sd in rows:
            w.writerow([steps, wall, succ, 0.0, succ, 0.0, 0, ""] + ([sd] if std else []))


def test_learning_speed_reads_the_marks_from_progress_csv(tmp_path):
    import io
    import zipfile

    import torch

    from experiments.training.learning_speed import summarize, table

    a = tmp_path / "a"
    a.mkdir()
    _progress(a / "progress.csv", [(0, 0.0, 0.0, 0.37), (10**6, 2.0, 0.95, 0.5), (2 * 10**6, 4.9, 0.97, 0.8),
                                  (3 * 10**6, 5.2, 0.99, 1.2), (4 * 10**6, 6.0, 0.98, 1.5)])
    s = summarize(a, minutes=5.0, target=0.97)
    assert s["env_steps"] == 4 * 10**6 and s["best"] == 0.99 and s["best_at_min"] == 5.2
    assert s["at_minutes"] == 0.97 and s["best_within"] == 0.97 and s["first_target_min"] == 4.9
    assert s["std"] == 1.5 and s["std_source"] == "progress.csv"
    assert summarize(a, minutes=5.0, target=1.0)["first_target_min"] is None
    # a run without the std column: the std of its newest policy file
    b = tmp_path / "b"
    (b / "checkpoints").mkdir(parents=True)
    _progress(b / "progress.csv", [(0, 0.0, 0.0, 0), (10**6, 6.0, 0.9, 0)], std=False)
    for name, sd in (("model.zip", 0.3), ("checkpoints/5000_steps_model.zip", 0.6),
                     ("checkpoints/20000_steps_model.zip", 2.0)):
        buf = io.BytesIO()
        torch.save({"log_std": torch.log(torch.full((3,), sd))}, buf)
        with zipfile.ZipFile(b / name, "w") as z:
            z.writestr("policy.pth", buf.getvalue())
    s = summarize(b, minutes=5.0, target=0.97)
    assert s["std"] == pytest.approx(2.0) and s["std_source"] == "20000_steps_model.zip"
    assert s["at_minutes"] == 0.0 and s["best"] == 0.9  # only the untrained policy within 5 min
    assert "| never |" in table([a, b], 5.0, 0.97).splitlines()[-1]
    with pytest.raises(ConfigError, match="no progress.csv"):
        summarize(tmp_path, 5.0, 0.97)
