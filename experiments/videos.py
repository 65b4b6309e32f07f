"""``python -m experiments.videos``: the command's name, kept; the code is
:mod:`experiments.studies.videos`."""

import sys

from experiments.studies.videos import main

if __name__ == "__main__":
    sys.exit(main())
