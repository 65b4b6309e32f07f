"""``python -m experiments.fingerprint``: the command's name, kept; the code is
:mod:`experiments.training.fingerprint`."""

import sys

from experiments.training.fingerprint import main

if __name__ == "__main__":
    sys.exit(main())
