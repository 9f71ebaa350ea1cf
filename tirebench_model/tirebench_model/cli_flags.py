"""One flag name per concept across the ``tirebench`` subcommands.

Every subcommand that takes a parameter set, a maneuver-set file or an output
location declares it through these helpers, so the same thing has the same
name everywhere:

=================  ====================  ===========================================
concept            flag                  old spellings (still accepted, with a note)
=================  ====================  ===========================================
parameter set      ``--params``          ``--parameters``, ``-p``, ``--parameter-set``,
                                         ``--bench``
maneuver set file  ``--maneuver-set``    ``--maneuvers``
output location    ``-o`` / ``--out``    ``--output``
=================  ====================  ===========================================

Why the old spellings are accepted rather than refused: they are in users'
shell scripts, notes and earlier READMEs, and a renamed flag is not a change of
meaning, so refusing them would break working command lines for no safety
gain.  Each use prints one line on stderr naming the new flag, so scripts get
updated; the aliases are hidden from ``--help``, which shows only the new
names.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable, Sequence

PARAMS_FLAG = "--params"
MANEUVER_SET_FLAG = "--maneuver-set"
OUT_FLAG = "--out"

DEPRECATED_PARAMS = ("--parameters", "-p", "--parameter-set", "--bench")
DEPRECATED_MANEUVER_SET = ("--maneuvers",)
DEPRECATED_OUT = ("--output",)


class _DeprecatedAlias(argparse.Action):
    """Store the value under the new flag's destination and say the new name once."""

    def __init__(
        self,
        option_strings: list[str],
        dest: str,
        new_flag: str,
        *,
        default: object = None,
        type: Callable[[str], object] | None = None,
        metavar: str | None = None,
        help: str | None = None,
    ) -> None:
        # The keywords _add_with_aliases gives add_argument, which hands them on to the Action.
        self.new_flag = new_flag
        super().__init__(
            option_strings, dest, default=default, type=type, metavar=metavar, help=help
        )

    def __call__(
        self,
        parser: argparse.ArgumentParser,
        namespace: argparse.Namespace,
        values: str | Sequence[object] | None,
        option_string: str | None = None,
    ) -> None:
        print(
            f"{parser.prog}: {option_string} is deprecated, use {self.new_flag} "
            "(the same meaning; the old name will be removed)",
            file=sys.stderr,
        )
        setattr(namespace, self.dest, values)


def _add_with_aliases(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    names: Sequence[str],
    dest: str,
    deprecated: Sequence[str],
    *,
    default: object,
    help: str,
    metavar: str | None = None,
    type: Callable[[str], object] | None = None,
) -> None:
    # metavar=None is argparse's own default (the dest's name). add_argument's type takes no
    # None: without a type the text stays as it is, which str does.
    conversion: Callable[[str], object] = str if type is None else type
    parser.add_argument(
        *names, dest=dest, default=default, help=help, metavar=metavar, type=conversion
    )
    for old in deprecated:
        parser.add_argument(
            old,
            dest=dest,
            action=_DeprecatedAlias,
            new_flag=names[-1],
            default=argparse.SUPPRESS,  # never overwrite the new flag's default
            help=argparse.SUPPRESS,
            type=conversion,
            metavar=metavar,
        )


def add_params_option(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    *,
    default: str | None = "bench",
    help: str = "parameter set name or YAML file (default bench)",
    deprecated: Sequence[str] = (),
) -> None:
    """``--params NAME|FILE`` (destination ``params``); ``deprecated``: old names accepted."""
    _add_with_aliases(
        parser, (PARAMS_FLAG,), "params", deprecated, default=default, help=help, metavar="SET"
    )


def add_maneuver_set_option(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    *,
    help: str,
    deprecated: Sequence[str] = (),
) -> None:
    """``--maneuver-set NAME|FILE`` (destination ``maneuver_set``, default None)."""
    _add_with_aliases(
        parser,
        (MANEUVER_SET_FLAG,),
        "maneuver_set",
        deprecated,
        default=None,
        help=help,
        metavar="SET",
    )


def add_out_option(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    *,
    help: str,
    default: object = None,
    type: Callable[[str], object] | None = None,
    deprecated: Sequence[str] = (),
) -> None:
    """``-o/--out PATH`` (destination ``out``); ``default``/``type`` as argparse takes them."""
    _add_with_aliases(
        parser, ("-o", OUT_FLAG), "out", deprecated, default=default, help=help, type=type
    )
