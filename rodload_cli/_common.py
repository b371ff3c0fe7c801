"""Shared pieces of the command line: parser, errors, vector options, safe output files.

The checks every command makes before it writes a file (not a directory, not one of its
inputs, a folder it can create) run before any work, so a mistake costs no computing.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
import tempfile
from collections.abc import Iterable
from pathlib import Path

# A number in any notation Python's float() reads, with a leading minus: -2, -2.5, -.5, -2e-2,
# -9.81E0, -inf, -nan; or such numbers separated by commas, the first negative (a 3-vector
# written -2e-2,0,1, or "-2e-2, 0, 1" split by the shell into "-2e-2," "0," "1"). argparse's
# own matcher takes only -2 and -2.5, so "-2e-2" would be read as an option.
_NUMBER = r"(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?|inf|infinity|nan"
NEGATIVE_NUMBER = re.compile(rf"^-({_NUMBER})(,\s*[-+]?({_NUMBER}))*,?$", re.IGNORECASE)


class CliError(Exception):
    """An error the command line reports in one line and exits with `status`."""

    def __init__(self, message: str, status: int = 2) -> None:
        super().__init__(message)
        self.status = status


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions as written; an option's default appended as a value when its help omits it.

    Nothing is appended for a default of None or False (an option that is off unless given),
    nor when the help already says "default"; three numbers show as "0 0 -9.81".
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        # `is`, not `in`: 0 == False, and a default of 0 is a value to show
        if ("default" in text.lower() or default is None or default is False
                or default == argparse.SUPPRESS or not action.option_strings
                or action.required):
            return text
        if isinstance(default, list | tuple):
            shown = " ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in default)
        else:
            shown = f"{default:g}" if isinstance(default, float) else str(default)
        return f"{text} (default {shown.replace('%', '%%')})"

    def _format_args(self, action: argparse.Action, default_metavar: str) -> str:
        if isinstance(action, VectorAction):  # one or three words, shown as the three
            return "X Y Z"
        return super()._format_args(action, default_metavar)


class Parser(argparse.ArgumentParser):
    """`argparse.ArgumentParser` that reads -2e-2 as a number, not an option.

    Sub-parsers made by `add_subparsers` are of the same class and use `HelpFormatter`.
    """

    def __init__(self, *args, **kwargs) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER

    def error(self, message: str):
        """Usage and message on standard error, as argparse does; then `UsageError` (exit 2)."""
        self.print_usage(sys.stderr)
        print(f"{self.prog}: error: {message}", file=sys.stderr)
        raise UsageError(message)


class UsageError(SystemExit):
    """A command line argparse refused (exit status 2); `message` says what and why."""

    def __init__(self, message: str) -> None:
        super().__init__(2)
        self.message = message


class VersionAction(argparse.Action):
    """``--version``: rodload's version from the package metadata, read only when asked."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="print rodload's version and exit"):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"rodload {rodload_version()}")
        parser.exit()


def rodload_version() -> str:
    """The installed package's version (its metadata), or "unknown" when not installed."""
    from importlib import metadata

    try:
        return metadata.version("rodload")
    except metadata.PackageNotFoundError:
        return "unknown (not installed)"


def vector3(text: str) -> float:
    """One number of a 3-vector: finite; ArgumentTypeError naming what came otherwise."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


class VectorAction(argparse.Action):
    """A 3-vector option given as three words ``X Y Z`` or as one ``X,Y,Z``.

    A comma, spaces, or both separate (``1, 2, 3`` too); negative numbers in
    any notation (-2e-2) are numbers, not options (`Parser`). Stores a tuple of 3 floats.
    """

    def __call__(self, parser, namespace, values, option_string=None):
        given = " ".join(values)
        words = re.split(r"\s*,\s*|\s+", given.strip())
        if len(words) != 3:
            raise argparse.ArgumentError(
                self, f"expected three numbers, as X Y Z or X,Y,Z, got {len(words)} "
                      f"({given!r})")
        try:
            vector = tuple(vector3(w) for w in words)
        except argparse.ArgumentTypeError as exc:
            raise argparse.ArgumentError(self, str(exc)) from None
        setattr(namespace, self.dest, vector)


def positive_int(text: str) -> int:
    """Argparse type for a whole number >= 1."""
    return int_at_least(1)(text)


def int_at_least(minimum: int):
    """Argparse type for a whole number >= `minimum` (the message states the bound)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"expected a whole number >= {minimum}, got {value}")
        return value

    parse.__name__ = f"whole number >= {minimum}"
    return parse


def add_vector(parser: argparse.ArgumentParser, flag: str, default, help: str, *,
               required: bool = False) -> None:
    """Add a 3-vector option, ``--force X Y Z`` or ``--force X,Y,Z`` (`VectorAction`)."""
    parser.add_argument(flag, nargs="+", action=VectorAction, default=default,
                        required=required, help=f"{help}; X Y Z or X,Y,Z")


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def check_output_file(path: str | Path, option: str = "-o",
                      inputs: Iterable[tuple[str, str | Path | None]] = ()) -> Path:
    """Check, before any work, that `path` can be written as a new output file.

    Parameters
    ----------
    path : str or Path
        The file the command will write.
    option : str
        The option that named it (for the message).
    inputs : iterable of (option, path)
        The command's input files; None entries are skipped.

    Returns
    -------
    Path

    Raises
    ------
    CliError
        If `path` is a directory or one of the inputs (it would overwrite its own input), or
        if its folder cannot be created or written. A missing folder is not an error: the
        output is written into it (created at write time, `write_output`).
    """
    out = Path(path)
    if out.is_dir():
        raise CliError(f"{option}: {out} is a directory; expected the path of a file to write")
    for name, given in inputs:
        if given is not None and (_same_file(out, Path(given))
                                  or out.resolve() == Path(given).resolve()):
            raise CliError(f"{option}: {out} is also the input of {name}; expected another "
                           "path (the output would overwrite its own input)")
    _check_folder(out.parent, option, out)
    return out


def check_output_directory(path: str | Path, option: str = "-o",
                           inputs: Iterable[tuple[str, str | Path | None]] = ()) -> Path:
    """Check, before any work, that `path` can be (created and) written as an output folder.

    Raises
    ------
    CliError
        If `path` is an existing file or one of the inputs, or if it cannot be created or
        written. A missing folder is created by `make_output_directory` when the output is
        written.
    """
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise CliError(f"{option}: {out} is a file; expected a directory to write into")
    for name, given in inputs:
        if given is not None and Path(given).resolve() == out.resolve():
            raise CliError(f"{option}: {out} is also the input of {name}; expected another "
                           "directory")
    _check_folder(out, option, out)
    return out


def _check_folder(folder: Path, option: str, out: Path) -> None:
    """The nearest existing ancestor of `folder` must be a writable directory."""
    probe = folder if str(folder) else Path(".")
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise CliError(f"{option}: cannot write {out}: {probe} is a file, not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise CliError(f"{option}: cannot write {out}: no permission to write in {probe}")


def write_output(path: str | Path, data: str | bytes, option: str = "-o") -> Path:
    """Write a file whole or not at all (a temporary file renamed), creating its folder.

    Raises
    ------
    CliError
        On an OS error (disk full, permission): nothing is left at `path`.
    """
    out = Path(path)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "wb") as fh:
                fh.write(data.encode() if isinstance(data, str) else data)
            os.replace(tmp, out)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
    except OSError as exc:
        raise CliError(f"{option}: cannot write {out}: {exc.strerror or exc}") from None
    return out


def make_output_directory(path: str | Path, option: str = "-o") -> Path:
    """Create an output folder (and its parents) if missing."""
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise CliError(f"{option}: cannot create directory {out}: {exc.strerror}") from None
    return out


def say(command: str, message: str) -> None:
    """One line of progress or of what was written, on standard error (stdout stays data)."""
    print(f"rodload {command}: {message}", file=sys.stderr, flush=True)
