"""`python -m hpo_rs ...`: the Hydra task."""

from hpo_rs.run import main

if __name__ == "__main__":
    main()
