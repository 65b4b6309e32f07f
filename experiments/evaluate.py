"""``python -m experiments.evaluate``: the command's name, kept; the code is
:mod:`experiments.evaluation.evaluate`."""

import sys

from experiments.evaluation.evaluate import main

if __name__ == "__main__":
    sys.exit(main())
