"""``python -m experiments.diff_results``: the command's name, kept; the code is
:mod:`experiments.studies.diff_results`."""

from experiments.studies.diff_results import main

if __name__ == "__main__":
    main()
