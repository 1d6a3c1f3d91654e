"""The files of a run folder: JSON files, the learning curve, the checkpoints and the versions (``runner.py``).

Every write is atomic (``sb3_primitives.common.files``); a file that cannot be read is one ``CorruptFileError``
naming it and what to delete.
"""

from __future__ import annotations

import csv
import io
import json
import platform
import socket
import subprocess
from pathlib import Path
from typing import Any

import numpy as np
import stable_baselines3 as sb3
import torch as th
from stable_baselines3.common.base_class import BaseAlgorithm

from sb3_primitives.common.files import corrupt_file, read_json, save_atomic, write_json_atomic, write_text_atomic

CHECKPOINTS = "checkpoints"


def _write_json(path: Path, payload: Any) -> None:
    write_json_atomic(path, payload, indent=2, sort_keys=True)


def _read_json(path: Path) -> Any:
    return read_json(path, hint=f"delete it (or the run folder {path.parent}) to start the run again")


CURVE_FIELDS = ("phase", "env_id", "frames", "total_frames", "success_rate", "ci_low", "ci_high", "mean_reward", "usage")


def _write_curve(path: Path, rows: list[dict[str, Any]]) -> None:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=CURVE_FIELDS, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: json.dumps(row[k]) if k == "usage" else row[k] for k in CURVE_FIELDS})
    write_text_atomic(path, buffer.getvalue())


def _save_model(model: BaseAlgorithm, path: Path) -> None:
    save_atomic(path, model.save)


def _load_model(cls: type[BaseAlgorithm], path: Path, **kwargs: Any) -> BaseAlgorithm:
    """``cls.load(path, **kwargs)``; a checkpoint that cannot be read is one :class:`CorruptFileError` naming it."""
    try:
        return cls.load(path, device="cpu", **kwargs)
    except Exception as error:
        if not path.is_file():
            raise
        raise corrupt_file(path, error, f"delete the run folder {path.parent.parent} to start the run again") from error


def _remove_temporaries(folder: Path) -> None:
    """Remove the temporary files a killed writer left (``.<name>.<random>.tmp<suffix>``, common/files.py)."""
    for path in [*folder.glob(".*.tmp*"), *(folder / CHECKPOINTS).glob(".*.tmp*")]:
        path.unlink(missing_ok=True)


def _git(*args: str) -> str | None:
    try:
        root = Path(__file__).resolve().parents[2]
        out = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=10, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None


def versions() -> dict[str, Any]:
    """:return: Versions of Python and the libraries, the git commit (and whether the tree had changes), the host"""
    import gymnasium
    import sb3_contrib

    import sb3_primitives

    status = _git("status", "--porcelain", "--untracked-files=no")
    return dict(
        python=platform.python_version(),
        platform=platform.platform(),
        host=socket.gethostname(),
        sb3_primitives=sb3_primitives.__version__,
        stable_baselines3=sb3.__version__,
        sb3_contrib=sb3_contrib.__version__,
        torch=th.__version__,
        gymnasium=gymnasium.__version__,
        numpy=np.__version__,
        git_commit=_git("rev-parse", "HEAD"),
        git_dirty=None if status is None else bool(status),
    )


__all__ = ["CHECKPOINTS", "CURVE_FIELDS", "versions"]
