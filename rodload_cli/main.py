"""Entry point of `rodload`: one sub-command per module, imported only when it runs.

Each command module defines ``register(subparsers)``, which adds its parser and sets
``func(args) -> int | None``; modules keep heavy imports inside ``func`` so that
``rodload --help`` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from rodload._errors import DidNotConverge, ExitStatus, PartialShapeError
from rodload_cli._common import CliError

# Sub-command modules, in the order `rodload --help` lists them.
COMMAND_MODULES = (
    "rodload_cli.simulate",
    "rodload_cli.estimate",
    "rodload_cli.render",
    "rodload_cli.vision",
    "rodload_cli.study",
    "rodload_cli.bench",
)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="rodload",
        description="Tip force and moment of a thin elastic rod from its 3D shape.",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        status = args.func(args)
    except CliError as exc:
        print(f"rodload {args.command}: error: {exc}", file=sys.stderr)
        return exc.status
    except PartialShapeError as exc:  # before ValueError, of which it is a kind
        print(f"rodload {args.command}: partial shape refused: {exc}", file=sys.stderr)
        return ExitStatus.PARTIAL
    except ValueError as exc:  # bad input found past argument parsing
        print(f"rodload {args.command}: error: {exc}", file=sys.stderr)
        return ExitStatus.BAD_INPUT
    except DidNotConverge as exc:
        print(f"rodload {args.command}: did not converge: {exc}", file=sys.stderr)
        return ExitStatus.NOT_CONVERGED
    except KeyboardInterrupt:
        print(f"rodload {args.command}: interrupted", file=sys.stderr)
        return 130
    return int(status or 0)


if __name__ == "__main__":
    sys.exit(main())
