"""``python -m experiments.netns``: the command's name, kept; the code is
:mod:`experiments.studies.netns`."""

import sys

from experiments.studies.netns import main

if __name__ == "__main__":
    sys.exit(main())
