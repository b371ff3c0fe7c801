#!/usr/bin/env python3
"""Set-up and run with nothing but python3: a virtual environment from this project's files.

    python3 dev.py study    # the validation study (writes reports/)
    python3 dev.py test     # the test suite
    python3 dev.py rodload ARGS...   # any other command of the command line

The environment lives in .venv/ and is rebuilt when pyproject.toml or constraints.txt changes;
constraints.txt pins the numerical libraries to the versions the committed report was made with.
"""

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
STAMP = VENV / ".installed"


def ensure_environment() -> None:
    want = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()
                          + (ROOT / "constraints.txt").read_bytes()).hexdigest()
    if STAMP.exists() and STAMP.read_text() == want:
        return
    if not (BIN / "python").exists():
        print("dev.py: creating .venv", flush=True)
        venv.create(VENV, with_pip=True)
    # pip's own lines (each package as it is collected and installed) are the progress
    pip = [str(BIN / "python"), "-m", "pip", "install", "--disable-pip-version-check",
           "--progress-bar", "on"]
    print("dev.py: installing rodload with its test and simulation extras (a few minutes the "
          "first time; pip's progress follows)", flush=True)
    subprocess.run([*pip, "-c", str(ROOT / "constraints.txt"), "-e", f"{ROOT}[test]"],
                   check=True)
    STAMP.write_text(want)


def main(argv: list[str]) -> int:
    commands = {
        "study": [str(BIN / "rodload"), "study"],
        "test": [str(BIN / "python"), "-m", "pytest", "-q"],
        "rodload": [str(BIN / "rodload")],
    }
    if not argv or argv[0] not in commands:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    ensure_environment()
    return subprocess.call([*commands[argv[0]], *argv[1:]], cwd=ROOT)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
