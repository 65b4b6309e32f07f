"""``python -m experiments.tune``: the command's name, kept; the code is
:mod:`experiments.training.tune`."""

import sys

from experiments.training.tune import main

if __name__ == "__main__":
    sys.exit(main())
