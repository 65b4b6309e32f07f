"""``python -m experiments.train``: the command's name, kept; the code is
:mod:`experiments.training.train`."""

from experiments.evaluation.cli import run_command
from experiments.training.train import main

if __name__ == "__main__":
    run_command(main)  # after Ctrl-C the exit is bounded (exit_soon_if_interrupted)
