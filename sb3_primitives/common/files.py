"""Atomic writes of every result file (models, VecNormalize statistics, usage, reports, run states).

A result file is written into a temporary file in its own folder, flushed to disk, then moved over the old one with
``os.replace``: a reader (or a resumed run) sees the old file or the new one, never half of one, whatever stops the
writer (SIGKILL, a full disk, Ctrl-C). A failed write leaves no temporary file behind and raises an ``OSError`` whose
message names the file and says that the previous one is kept.

A file that is there but cannot be read back (a truncated or corrupted checkpoint, state or model) is reported with
:class:`CorruptFileError`, one line that names it.
"""

from __future__ import annotations

import contextlib
import functools
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any


class CorruptFileError(ValueError):
    """A file that exists but cannot be read back (truncated, corrupted); the message names it."""


def corrupt_file(path: str | os.PathLike, error: BaseException, hint: str = "") -> CorruptFileError:
    """
    :param path: The file that cannot be read
    :param error: What reading it raised
    :param hint: What to do about it (appended to the message)
    :return: A :class:`CorruptFileError` naming the file, on one line
    """
    reason = " ".join(f"{type(error).__name__}: {error}".split())
    if len(reason) > 160:
        reason = reason[:157] + "..."
    return CorruptFileError(f"{path} is corrupted or incomplete ({reason}){': ' + hint if hint else ''}")


def _temporary(path: Path) -> Path:
    """:return: a new empty temporary file beside ``path``, ending in its suffix (``np.savez`` / SB3 keep the name)."""
    handle, name = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}")
    os.close(handle)
    return Path(name)


def _fsync(path: Path) -> None:
    with open(path, "rb") as file:
        os.fsync(file.fileno())


def _write_error(path: Path, error: OSError) -> OSError:
    kept = "the previous file is kept" if path.exists() else "no file was written"
    message = f"cannot write {path}: {error.strerror or error} ({kept})"
    return OSError(error.errno, message) if error.errno else OSError(message)


def save_atomic(path: str | os.PathLike, save: Callable[[str], Any]) -> Path:
    """
    Run ``save(temporary path)`` (``model.save``, ``VecNormalize.save``, ``np.savez``...), then move the temporary file
    over ``path``. The temporary file is in the same folder and ends in ``path``'s suffix.

    :param path: The file to write (its folder must exist)
    :param save: Writes a whole file to the path it is given
    :return: ``path``
    :raises OSError: naming ``path`` when the write fails (the previous file is kept, the temporary one removed)
    """
    path = Path(path)
    tmp = _temporary(path)
    try:
        save(str(tmp))
        _fsync(tmp)
        os.replace(tmp, path)
    except OSError as error:
        raise _write_error(path, error) from error
    finally:
        tmp.unlink(missing_ok=True)
    return path


def atomic_save(save: Callable[..., Any], zip_suffix: bool = True) -> Callable[..., Any]:
    """
    Make a ``save(self, path, ...)`` method atomic (SB3's ``BaseAlgorithm.save``, ``VecNormalize.save``): a path is
    written through :func:`save_atomic`; a stream is passed through as it is.

    :param save: The method
    :param zip_suffix: Whether ``save`` appends ``.zip`` to a path without a suffix (SB3's ``save_to_zip_file``)
    :return: The atomic method
    """
    if getattr(save, "__atomic__", False):
        return save

    @functools.wraps(save)
    def atomic(self: Any, path: Any, *args: Any, **kwargs: Any) -> None:
        if not isinstance(path, (str, os.PathLike)):
            save(self, path, *args, **kwargs)
            return
        target = Path(path)
        if zip_suffix and target.suffix == "":
            target = target.with_name(target.name + ".zip")
        save_atomic(target, lambda tmp: save(self, tmp, *args, **kwargs))

    atomic.__atomic__ = True  # type: ignore[attr-defined]
    return atomic


@contextlib.contextmanager
def atomic_library_saves() -> Iterator[None]:
    """
    While active, SB3's ``BaseAlgorithm.save`` (every model: the final one, ``CheckpointCallback``'s, the best model of
    ``EvalCallback``) and ``VecNormalize.save`` write atomically; the methods are restored afterwards. The
    ``sb3-primitives train`` command runs rl-zoo3 in it, whose callbacks and final save call these methods.
    """
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.vec_env import VecNormalize

    saved = BaseAlgorithm.save, VecNormalize.save
    BaseAlgorithm.save = atomic_save(BaseAlgorithm.save)  # type: ignore[method-assign]
    VecNormalize.save = atomic_save(VecNormalize.save, zip_suffix=False)  # type: ignore[method-assign]
    try:
        yield
    finally:
        BaseAlgorithm.save, VecNormalize.save = saved  # type: ignore[method-assign]


@contextlib.contextmanager
def open_atomic(
    path: str | os.PathLike, mode: str = "w", encoding: str | None = "utf-8", newline: str | None = None
) -> Iterator[IO]:
    """
    ``with open_atomic(path) as file: ...``: the file appears at ``path`` (replacing the old one) only when the block
    ends without an exception.

    :param path: The file to write
    :param mode: ``"w"`` (text) or ``"wb"`` (bytes)
    :param encoding: Text encoding (ignored in binary mode)
    :param newline: As ``open``'s
    :raises OSError: naming ``path`` when the write fails (the previous file is kept, the temporary one removed)
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode must be 'w' or 'wb', got {mode!r}")
    path = Path(path)
    tmp = _temporary(path)
    try:
        with open(tmp, mode, encoding=None if "b" in mode else encoding, newline=newline) as file:
            yield file
            file.flush()
            os.fsync(file.fileno())
        os.replace(tmp, path)
    except OSError as error:
        raise _write_error(path, error) from error
    finally:
        tmp.unlink(missing_ok=True)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """
    :param path: The file
    :param text: Its whole content
    :return: ``path``
    """
    with open_atomic(path) as file:
        file.write(text)
    return Path(path)


def write_json_atomic(path: str | os.PathLike, payload: Any, indent: int = 1, sort_keys: bool = False) -> Path:
    """
    Write ``payload`` as JSON (and a final newline) atomically.

    :param path: The file
    :param payload: A JSON-serialisable object (it is serialised before the file is opened)
    :param indent: ``json.dumps``' indent
    :param sort_keys: ``json.dumps``' sort_keys
    :return: ``path``
    """
    return write_text_atomic(path, json.dumps(payload, indent=indent, sort_keys=sort_keys) + "\n")


def read_json(path: str | os.PathLike, hint: str = "") -> Any:
    """
    :param path: A JSON file
    :param hint: What to do when it cannot be read (in the error)
    :return: Its content
    :raises CorruptFileError: a file that is not valid JSON (truncated, corrupted)
    """
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except (ValueError, UnicodeDecodeError) as error:
        raise corrupt_file(path, error, hint) from None


__all__ = [
    "CorruptFileError",
    "atomic_library_saves",
    "atomic_save",
    "corrupt_file",
    "open_atomic",
    "read_json",
    "save_atomic",
    "write_json_atomic",
    "write_text_atomic",
]
