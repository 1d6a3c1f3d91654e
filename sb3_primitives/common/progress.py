"""Progress bars of ``sb3-primitives eval`` and ``reproduce``: tqdm's (an extra, as for SB3's ``progress_bar=True``).

:func:`wants_progress` is the rule of both commands: a bar when asked (``--progress-bar``), none when refused
(``--no-progress-bar``) or with ``--verbose 0``, else one when stderr is a terminal. :func:`bar` is a tqdm bar on
stderr, or a stand-in that does nothing when none is wanted or tqdm is not installed (``pip install
'sb3-primitives[extra]'``). :func:`write` prints a line above the bars (tqdm's ``write``), or plainly without tqdm.
"""

from __future__ import annotations

import importlib.util
import sys
from typing import Any


class NoBar:
    """A stand-in for a tqdm bar that shows nothing."""

    n = 0
    total: int | None = None

    def update(self, n: int = 1) -> None:
        self.n += n

    def refresh(self) -> None:
        pass

    def set_postfix_str(self, text: str = "", refresh: bool = True) -> None:
        pass

    def set_description_str(self, text: str = "", refresh: bool = True) -> None:
        pass

    def close(self) -> None:
        pass

    def __enter__(self) -> NoBar:
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


def has_tqdm() -> bool:
    """:return: whether tqdm is installed (the extra ``sb3-primitives[extra]``)."""
    return importlib.util.find_spec("tqdm") is not None


def wants_progress(option: bool | None, verbose: int = 1) -> bool:
    """
    :param option: ``--progress-bar`` (True), ``--no-progress-bar`` (False) or neither (None)
    :param verbose: ``--verbose``: 0 shows no bar unless ``--progress-bar`` asks for one
    :return: Whether to show progress bars: as asked, else when ``verbose >= 1`` and stderr is a terminal
    """
    if option is not None:
        return bool(option)
    isatty = getattr(sys.stderr, "isatty", None)
    return verbose >= 1 and callable(isatty) and bool(isatty())


def bar(enabled: bool, total: int | None, desc: str, unit: str = "it", leave: bool | None = None, initial: int = 0) -> Any:
    """
    :param enabled: Show it (else, or without tqdm, a :class:`NoBar`)
    :param total: The count at the end (None: unknown)
    :param desc: The text before the bar
    :param unit: What is counted (``"episode"``, ``"frame"``, ``"run"``)
    :param leave: Keep the finished bar on screen (None, tqdm's rule: only a bar that is not inside another one)
    :param initial: The count it starts from (a resumed run's frames)
    :return: A tqdm bar on stderr, or a :class:`NoBar`
    """
    if not enabled or not has_tqdm():
        return NoBar()
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, leave=leave, initial=initial, file=sys.stderr, dynamic_ncols=True)


def write(line: str) -> None:
    """Print a line on stdout, above any bar (tqdm's ``write``)."""
    if has_tqdm():
        from tqdm import tqdm

        tqdm.write(line, file=sys.stdout)
        sys.stdout.flush()
    else:
        print(line, flush=True)


__all__ = ["NoBar", "bar", "has_tqdm", "wants_progress", "write"]
