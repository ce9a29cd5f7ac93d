"""`python -m hpo_rs ...` or `hpo-rs ...`: the Hydra task; `... play <job dir>`: watch a policy."""

import sys


def main() -> None:
    """The command line: `play` renders a saved policy; anything else goes to Hydra."""
    from hpo_rs.execution import quiet_jax_probe

    quiet_jax_probe()  # a sweep's config resolvers may probe an env, starting JAX, first
    if sys.argv[1:2] == ["play"]:
        from hpo_rs.policies import main as play

        sys.exit(play(sys.argv[2:]))
    from hpo_rs.command_line import QuotingError, prepare_argv
    from hpo_rs.run import main as task

    try:
        sys.argv[1:] = prepare_argv(sys.argv[1:])
    except QuotingError as err:
        sys.exit(f"error: {err}")
    task()


if __name__ == "__main__":
    main()
