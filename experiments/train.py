"""``python -m experiments.train``: the command's name, kept; the code is
:mod:`experiments.training.train`."""

import sys

from experiments.training.train import main

if __name__ == "__main__":
    sys.exit(main())
