"""`python -m hpo_rs ...`: the Hydra task; `python -m hpo_rs play <job dir>`: watch a policy."""

import sys

if __name__ == "__main__":
    if sys.argv[1:2] == ["play"]:
        from hpo_rs.policies import main as play

        sys.exit(play(sys.argv[2:]))
    from hpo_rs.command_line import QuotingError, prepare_argv
    from hpo_rs.run import main

    try:
        sys.argv[1:] = prepare_argv(sys.argv[1:])
    except QuotingError as err:
        sys.exit(f"error: {err}")
    main()
