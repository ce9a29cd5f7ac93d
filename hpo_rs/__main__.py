"""`python -m hpo_rs ...`: the Hydra task."""

import sys

from hpo_rs.command_line import QuotingError, prepare_argv
from hpo_rs.run import main

if __name__ == "__main__":
    try:
        sys.argv[1:] = prepare_argv(sys.argv[1:])
    except QuotingError as err:
        sys.exit(f"error: {err}")
    main()
