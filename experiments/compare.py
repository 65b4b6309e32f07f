"""``python -m experiments.compare``: the command's name, kept; the code is
:mod:`experiments.studies.compare`."""

import sys

from experiments.studies.compare import main

if __name__ == "__main__":
    sys.exit(main())
