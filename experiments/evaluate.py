"""``python -m experiments.evaluate``: the command's name, kept; the code is
:mod:`experiments.evaluation.evaluate`."""

import sys

from experiments.evaluation.cli import exit_soon_if_interrupted
from experiments.evaluation.evaluate import main

if __name__ == "__main__":
    code = main()
    exit_soon_if_interrupted(code)  # an interrupted run is written: the exit's joins at most 3 s
    sys.exit(code)
