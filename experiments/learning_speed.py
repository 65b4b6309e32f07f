"""``python -m experiments.learning_speed``: the command's name, kept; the code is
:mod:`experiments.training.learning_speed`."""

import sys

from experiments.training.learning_speed import main

if __name__ == "__main__":
    sys.exit(main())
