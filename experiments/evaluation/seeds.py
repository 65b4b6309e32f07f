"""The seed ranges this project reserves, in one table, so that none is used for two jobs.

Random missions are seeds (``wpmpc_gym.mission.sample_mission`` draws from the episode's
generator), so a held-out set is a seed range. Training and model selection must never touch an
evaluation range: ``experiments.training.train`` refuses validation seeds that overlap one.

| range | job | file |
|---|---|---|
| 100000-100099 | held-out evaluation (MPC tuning, ablation, comparison) | configs/scenarios/random_heldout.yaml |
| 100100-100299 | held-out evaluation, untouched by tuning | configs/scenarios/random_untouched.yaml |
| 200000-200999 | validation of learned policies (model selection) | configs/ppo/ppo.yaml |
| 300000-303999 | adversarial family, tune range (mission seeds) | configs/scenarios/adversarial_tune.yaml |
| 310000-317999 | adversarial family, untuned range | configs/scenarios/adversarial_test.yaml |
| 500000-500999 | reliability sweep, distributed benchmark | configs/scenarios/sweep_1000.yaml |
| 700000-700999 | fresh range for the braking-aware predictive mode | configs/scenarios/random_fresh_1000.yaml |
| 800000-800299 | fresh range for the 0.4 learned agents (random family) | configs/scenarios/random_fresh_300.yaml |
| 810000-810299 | held-out paper-like missions (the training family) | configs/scenarios/paper_like_heldout.yaml |
| 900000-900099 | held-out courses, easy tier | configs/scenarios/course_easy_heldout.yaml |
| 900100-900199 | held-out courses, medium tier | configs/scenarios/course_medium_heldout.yaml |
| 900200-900299 | held-out courses, hard tier | configs/scenarios/course_hard_heldout.yaml |
| 910000-910999 | validation of course-trained policies (reserved) | - |
| 920000-920099 | held-out random missions with a turned box | configs/scenarios/rotated_heldout.yaml |
| 930000-930149 | the safety filter's tuning set (random and paper-like missions) | configs/scenarios/filter_tune.yaml |
| 930200-930239 | the safety filter's stress tuning set (perturbed) | configs/scenarios/filter_tune_stress.yaml |
| 930300-930499 | the safety filter's course tuning set (hard courses) | configs/scenarios/filter_tune_courses.yaml |
| 930500-930899 | the safety filter's paper-like tuning set | configs/scenarios/filter_tune_paper_like.yaml |
| 940000-940099 | the robustness grid (model error, push, wind, noise, delay) | configs/scenarios/robustness.yaml |
| 941000-941099 | robustness: hidden cases, never looked at while building agents (reserved) | - |
| >= 10000000 | training envs' generators (``experiments.training.train.TRAIN_SEED_BASE``) | - |
"""

from __future__ import annotations

#: (first, last, job) of every range that evaluation owns: training and selection stay out.
EVALUATION_RANGES: tuple[tuple[int, int, str], ...] = (
    (100000, 100299, "the held-out evaluation sets (random_heldout, random_untouched)"),
    (300000, 303999, "the adversarial family's tune range"),
    (310000, 317999, "the adversarial family's untuned range"),
    (500000, 500999, "the reliability sweep"),
    (700000, 700999, "the fresh evaluation range (random_fresh_1000)"),
    (800000, 800299, "the learned agents' fresh range (random_fresh_300)"),
    (810000, 810299, "the held-out paper-like missions (paper_like_heldout)"),
    (900000, 900299, "the held-out course sets (course_<tier>_heldout)"),
    (920000, 920099, "the held-out turned-box missions (rotated_heldout)"),
    (930000, 930149, "the safety filter's tuning set (filter_tune)"),
    (930200, 930239, "the safety filter's stress tuning set (filter_tune_stress)"),
    (930300, 930499, "the safety filter's course tuning set (filter_tune_courses)"),
    (930500, 930899, "the safety filter's paper-like tuning set (filter_tune_paper_like)"),
    (940000, 940099, "the robustness grid (robustness)"),
    (941000, 941099, "the robustness grid's hidden cases (reserved)"),
)


def overlap(first: int, count: int) -> str | None:
    """The evaluation range that seeds first..first+count-1 touch, or None."""
    last = first + count - 1
    for lo, hi, job in EVALUATION_RANGES:
        if first <= hi and last >= lo:
            return f"{lo}-{hi} ({job})"
    return None
