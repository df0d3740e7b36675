"""`python -m server serve ...`: the server's commands without loading every other `vsearch` subcommand."""

import sys

from server.cli import register
from vsearch_core.cli import CliError, Parser


def main(argv: list[str] | None = None) -> int:
    parser = Parser(prog="python -m server")
    register(parser.add_subparsers(dest="command", required=True, metavar="COMMAND"))
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except CliError as err:
        print(f"{parser.prog} {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
