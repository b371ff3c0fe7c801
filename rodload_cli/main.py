"""Entry point of `rodload`: the sub-commands of each module in `COMMAND_MODULES`.

Each command module defines ``register(subparsers)``, which adds its parser and sets
``func(args) -> int | None``. Building the parser imports no numpy, SciPy, OpenCV, matplotlib,
Dask, rodload, sim or scenarios (tests/test_cli_main.py): those are imported inside ``func``,
so that ``rodload --help``, ``rodload --version`` and ``rodload COMMAND --help`` start at once.
With ``--json``, an error is also one JSON object on standard output (`report_error`).
"""

from __future__ import annotations

import importlib
import json
import os
import sys

from rodload_cli._common import CliError, Parser, UsageError, VersionAction

ONE_CORE = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
ONE_CORE_COMMANDS = ("bench",)
"""Commands whose figures are per core: the thread variables `ONE_CORE` are set to 1 for them
before anything imports numpy and its BLAS."""

# Sub-command modules, in the order `rodload --help` lists them.
COMMAND_MODULES = (
    "rodload_cli.simulate",
    "rodload_cli.estimate",
    "rodload_cli.render",
    "rodload_cli.vision",
    "rodload_cli.track",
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
    parser.add_argument("--version", action=VersionAction)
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


STATUS_NAMES = {2: "bad input", 3: "singular", 4: "partial", 5: "not converged",
                6: "unreliable", 130: "interrupted"}
"""The "status" word of a JSON error object (docs/conventions.md, "Exit statuses")."""


def wants_json(argv: list[str]) -> bool:
    """Whether the command line asks for JSON output (``--json`` before any ``--``)."""
    words = argv[:argv.index("--")] if "--" in argv else argv
    return "--json" in words


def report_error(command: str | None, kind: str | None, message: str, status: int,
                 as_json: bool) -> int:
    """One line on standard error; with --json also one JSON object on standard output.

    The line is "rodload COMMAND: KIND: MESSAGE"; the object is ``{"status": ...,
    "exit_status": ..., "message": ...}``, `status` a word of `STATUS_NAMES`. Returns
    `status`.
    """
    prefix = f"rodload {command}" if command else "rodload"
    print(f"{prefix}: {kind}: {message}" if kind else f"{prefix}: {message}", file=sys.stderr)
    if as_json:
        print(json.dumps({"status": STATUS_NAMES.get(int(status), "error"),
                          "exit_status": int(status), "message": message}))
        sys.stdout.flush()
    return int(status)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    as_json = wants_json(argv)
    if argv[:1] and argv[0] in ONE_CORE_COMMANDS:
        for var in ONE_CORE:
            os.environ.setdefault(var, "1")
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
    except UsageError as exc:  # argparse printed usage and the message on standard error
        if as_json:
            print(json.dumps({"status": STATUS_NAMES[2], "exit_status": 2,
                              "message": exc.message}))
            sys.stdout.flush()
        raise
    except KeyboardInterrupt:
        return report_error(None, None, "interrupted", 130, as_json)
    from rodload._errors import DidNotConverge, ExitStatus, PartialShapeError

    as_json = bool(getattr(args, "json", False))
    command = args.command
    try:
        status = args.func(args)
    except CliError as exc:
        return report_error(command, "error", str(exc), exc.status, as_json)
    except PartialShapeError as exc:  # before ValueError, of which it is a kind
        return report_error(command, "partial shape refused", str(exc), ExitStatus.PARTIAL,
                            as_json)
    except ValueError as exc:  # bad input found past argument parsing
        return report_error(command, "error", str(exc), ExitStatus.BAD_INPUT, as_json)
    except DidNotConverge as exc:
        return report_error(command, "did not converge", str(exc), ExitStatus.NOT_CONVERGED,
                            as_json)
    except OSError as exc:  # a file the command could not read or write
        where = f"{exc.filename}: " if exc.filename else ""
        return report_error(command, "error", f"{where}{exc.strerror or exc}",
                            ExitStatus.BAD_INPUT, as_json)
    except KeyboardInterrupt:  # one line; a Dask sweep's workers ignore SIGINT (_runner)
        return report_error(command, None, "interrupted (results written so far are kept)",
                            130, as_json)
    return int(status or 0)


if __name__ == "__main__":
    sys.exit(main())
