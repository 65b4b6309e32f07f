"""``python -m experiments.hold``: the command's name, kept; the code is
:mod:`experiments.studies.hold`."""

import sys

from experiments.studies.hold import main

if __name__ == "__main__":
    sys.exit(main())
