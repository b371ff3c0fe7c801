"""Content-addressed cache of solved rod shapes (no pickle).

An entry is two files named by the SHA-256 key of everything that defines the solve (rod,
loads, gravity, clamp pose, solver and its settings, package versions): ``KEY.npz`` holds the
knot arrays, ``KEY.json`` a header with the inputs and the SHA-256 of the ``.npz`` bytes. An
entry whose header, checksum or arrays do not match is corrupt: it is counted, ignored and
recomputed (then overwritten).
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from importlib import metadata
from pathlib import Path

import numpy as np

from rodload import Rod, rod_from_dict
from sim._equilibrium import RodEquilibrium

FORMAT = 1


def _versions(solver: str) -> dict[str, str]:
    names = ["rodload", "numpy", "scipy"] + (["exudyn"] if solver == "exudyn" else [])
    out = {}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def _floats(a) -> list:
    return np.asarray(a, dtype=float).tolist()


class ShapeCache:
    """A directory of solved equilibria, keyed by their inputs' content.

    Parameters
    ----------
    directory : str or Path
        Created if missing.

    Attributes
    ----------
    hits, misses, corrupt : int
        Counters since construction (a corrupt entry also counts as a miss).
    """

    def __init__(self, directory: str | Path) -> None:
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.hits = 0
        self.misses = 0
        self.corrupt = 0

    @staticmethod
    def inputs(rod: Rod, force, moment, gravity, solver: str, settings: dict,
               clamp_position, clamp_rotation) -> dict:
        """The canonical description of a solve that the key hashes (JSON-ready)."""
        return {"format": FORMAT, "rod": rod.as_dict(), "force": _floats(force),
                "moment": _floats(moment), "gravity": _floats(gravity),
                "clamp_position": _floats(clamp_position),
                "clamp_rotation": _floats(clamp_rotation), "solver": solver,
                "settings": settings, "versions": _versions(solver)}

    @staticmethod
    def key(inputs: dict) -> str:
        """SHA-256 of the canonical JSON of `inputs` (hex)."""
        text = json.dumps(inputs, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def _paths(self, key: str) -> tuple[Path, Path]:
        return self.directory / f"{key}.npz", self.directory / f"{key}.json"

    def load(self, inputs: dict) -> RodEquilibrium | None:
        """The cached equilibrium for `inputs`, or None if absent or corrupt."""
        key = self.key(inputs)
        npz_path, json_path = self._paths(key)
        if not npz_path.exists() and not json_path.exists():
            return None
        try:
            header = json.loads(json_path.read_text())
            blob = npz_path.read_bytes()
            if header.get("key") != key or header.get("inputs") != inputs:
                raise ValueError("header does not match the key")
            if hashlib.sha256(blob).hexdigest() != header.get("sha256"):
                raise ValueError("checksum mismatch")
            with np.load(io.BytesIO(blob), allow_pickle=False) as data:
                s, p, r = data["knot_s"], data["knot_positions"], data["knot_frames"]
            k = len(s)
            if k < 2 or p.shape != (k, 3) or r.shape != (k, 3, 3):
                raise ValueError("array shapes do not match")
        except (OSError, ValueError, KeyError, json.JSONDecodeError):
            self.corrupt += 1
            return None
        rod = rod_from_dict(inputs["rod"])
        return RodEquilibrium(
            rod=rod, force=np.array(inputs["force"]), moment=np.array(inputs["moment"]),
            gravity=np.array(inputs["gravity"]), solver=inputs["solver"], knot_s=s,
            knot_positions=p, knot_frames=r, settings=inputs["settings"],
            info={"cache": "hit", "key": key})

    def store(self, inputs: dict, equilibrium: RodEquilibrium) -> str:
        """Write an entry (atomically: temporary files, then rename); returns its key."""
        key = self.key(inputs)
        npz_path, json_path = self._paths(key)
        buffer = io.BytesIO()
        np.savez(buffer, knot_s=equilibrium.knot_s, knot_positions=equilibrium.knot_positions,
                 knot_frames=equilibrium.knot_frames)
        blob = buffer.getvalue()
        header = {"key": key, "sha256": hashlib.sha256(blob).hexdigest(), "inputs": inputs}
        for path, data in ((npz_path, blob), (json_path, json.dumps(header, indent=1).encode())):
            tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
            tmp.write_bytes(data)
            os.replace(tmp, path)
        return key

    def get_or_solve(self, *, rod, force, moment, gravity, solver, settings, clamp_position,
                     clamp_rotation, compute) -> RodEquilibrium:
        """The cached equilibrium, or `compute()` stored under its key."""
        inputs = self.inputs(rod, force, moment, gravity, solver, settings, clamp_position,
                             clamp_rotation)
        cached = self.load(inputs)
        if cached is not None:
            self.hits += 1
            return cached
        self.misses += 1
        result = compute()
        self.store(inputs, result)
        return result
