"""``python -m experiments.cube_placement``: the command's name, kept; the code is
:mod:`experiments.studies.cube_placement`."""

from experiments.studies.cube_placement import main

if __name__ == "__main__":
    main()
