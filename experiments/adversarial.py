"""``python -m experiments.adversarial``: the command's name, kept; the code is
:mod:`experiments.studies.adversarial`."""

from experiments.studies.adversarial import main

if __name__ == "__main__":
    main()
