"""Entry point of `rodload`: one sub-command per module, imported only when it runs.

Each command module defines ``register(subparsers)``, which adds its parser and sets
``func(args) -> int | None``; modules keep heavy imports inside ``func`` so that
``rodload --help`` stays fast.
"""

from __future__ import annotations

import importlib
import os
import sys

from rodload_cli._common import CliError, Parser

ONE_CORE = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
ONE_CORE_COMMANDS = ("bench",)
"""Commands whose figures are per core: the thread variables `ONE_CORE` are set to 1 for them
before anything (the parser included: it shows rodload's defaults) imports numpy and its
BLAS."""

# Sub-command modules, in the order `rodload --help` lists them.
COMMAND_MODULES = (
    "rodload_cli.simulate",
    "rodload_cli.estimate",
    "rodload_cli.render",
    "rodload_cli.vision",
    "rodload_cli.study",
    "rodload_cli.bench",
)


def build_parser() -> Parser:
    parser = Parser(
        prog="rodload",
        description="Tip force and moment of a thin elastic rod from its 3D shape.\n\n"
                    "Exit statuses: 0 done, 2 bad input, 3 singular (no estimate), 4 partial "
                    "shape refused,\n5 did not converge, 6 done but flagged unreliable "
                    "(docs/conventions.md).",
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
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv[:1] and argv[0] in ONE_CORE_COMMANDS:
        for var in ONE_CORE:
            os.environ.setdefault(var, "1")
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
    except KeyboardInterrupt:
        print("rodload: interrupted", file=sys.stderr)
        return 130
    from rodload._errors import DidNotConverge, ExitStatus, PartialShapeError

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
    except OSError as exc:  # a file the command could not read or write
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"rodload {args.command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return ExitStatus.BAD_INPUT
    except KeyboardInterrupt:  # one line; a Dask sweep's workers ignore SIGINT (_runner)
        print(f"rodload {args.command}: interrupted (results written so far are kept)",
              file=sys.stderr)
        return 130
    return int(status or 0)


if __name__ == "__main__":
    sys.exit(main())
