"""The command line before Hydra sees it: two things Hydra's own handling gets wrong for us.

- `--cfg hydra -p hydra.sweeper --resolve` cannot resolve: Hydra drops the task keys before
  printing, and the sweeper's inputs interpolate them. Printing one `hydra.*` package of the
  whole config (`--cfg all`) is the same output, resolved.
- An override the shell split (spaces in an unquoted sweep such as `x=interval(0.1, 10)`)
  fails in Hydra's parser with a grammar error; we say which quoting was meant.
- A search range on a `search_space.` key, unquoted (`search_space.hpo.ent_coef=interval(0,
  0.5)`), is to Hydra a sweep over that key itself: a dead extra dimension while the range
  meant stays as it was. Refused with the quoting that makes it the key's value.
- Overrides on both sides of an option (`env=wipe -m hydra.sweeper.dry_run=true`) are
  refused by Hydra 1.3's argparse as "unrecognized arguments" (hydra issue #3053, fixed
  upstream after 1.3.8 by PR #3133); such a line gets its options first, then the overrides in
  their order.
"""

from __future__ import annotations

from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import OverrideParseException

# Hydra's options that take a value: the next argument is no override
_VALUED = {"--cfg", "-c", "--package", "-p", "--config-path", "-cp", "--config-name", "-cn",
           "--config-dir", "-cd", "--info", "-i", "--experimental-rerun",
           "--shell-completion", "-sc"}  # fmt: skip


# `--info` takes an optional value, one of these (Hydra's own choices)
_INFO_CHOICES = {"all", "config", "defaults", "defaults-tree", "plugins", "searchpath"}


class QuotingError(ValueError):
    """An override Hydra cannot parse; the message shows how to quote it."""


def _overrides(argv: list[str]) -> list[int]:
    """Positions of the arguments that are overrides."""
    positions, skip = [], False
    for i, arg in enumerate(argv):
        if skip:
            skip = False
        elif arg.startswith("-"):
            following = argv[i + 1] if i + 1 < len(argv) else ""
            # `--info` and `-i` take a value only when it is one of Hydra's choices
            skip = arg in _VALUED and (arg not in ("--info", "-i") or following in _INFO_CHOICES)
        else:
            positions.append(i)
    return positions


def _parses(parser: OverridesParser, text: str) -> str | None:
    """None when `text` is one valid override, else Hydra's message."""
    try:
        parser.parse_overrides([text])
    except OverrideParseException as err:
        lines = [x for x in str(err).strip().splitlines() if not x.startswith(("Error", "See"))]
        return lines[0] if lines else str(err).strip()
    return None


def _range_as_sweep(parser: OverridesParser, text: str) -> str | None:
    """The quoted form of `text` when it sweeps a `search_space.` key instead of setting it."""
    (override,) = parser.parse_overrides([text])
    if not (override.is_sweep_override() and override.key_or_group.startswith("search_space.")):
        return None
    key, _, value = text.partition("=")
    return f'{key}="{value}"'


def check_quoting(argv: list[str]) -> None:
    """Raise QuotingError for an override Hydra cannot parse, showing the quoting it needs."""
    parser = OverridesParser.create()
    positions = _overrides(argv)
    for n, i in enumerate(positions):
        error = _parses(parser, argv[i])
        if error is None:
            quoted = _range_as_sweep(parser, argv[i])
            if quoted is not None:
                raise QuotingError(
                    f"{argv[i]!r} is a sweep over the key itself to Hydra, not a new range for "
                    f"it (the range in the config would stay): quote the value, as in "
                    f"'{quoted}'"
                )
            continue
        following = positions[n + 1 :]
        for end in range(1, len(following) + 1):  # rejoin what the shell split at spaces
            joined = " ".join(argv[j] for j in [i, *following[:end]])
            if _parses(parser, joined) is None:
                raise QuotingError(
                    f"the shell split the override {joined!r} into {end + 1} arguments; "
                    f"quote it as one: '{joined}'"
                )
        raise QuotingError(
            f"cannot parse the override {argv[i]!r}: {error}. Quote an override with spaces, "
            "parentheses or brackets as a whole, e.g. 'algo.learning_rate=tag(log, "
            "interval(1e-5, 1e-3))'"
        )


def prepare_argv(argv: list[str]) -> list[str]:
    """Hydra's arguments: quoting checked, options before overrides, `--cfg hydra -p` resolvable."""
    check_quoting(argv)
    positions = _overrides(argv)
    out = list(argv)
    if positions and positions[-1] - positions[0] + 1 != len(positions):  # split by an option
        out = [a for i, a in enumerate(argv) if i not in positions] + [argv[i] for i in positions]
    package = next((out[i + 1] for i, a in enumerate(out[:-1]) if a in ("-p", "--package")), "")
    for i, arg in enumerate(out[:-1]):
        if arg in ("--cfg", "-c") and out[i + 1] == "hydra" and package.startswith("hydra"):
            out[i + 1] = "all"  # the package alone is printed either way
    return out
