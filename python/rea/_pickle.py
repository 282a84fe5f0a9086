"""Pickling rea's objects (issue 17): so that models and results travel to and from worker
processes (``ProcessPoolExecutor`` with any start method, ``multiprocessing``, Dask) and
through ``copy.deepcopy``.

- :class:`rea.Model` pickles as a versioned CBOR blob of its description, rebuilt and
  validated by Rust on unpickling (``crates/rea-py/src/pickle.rs``); :func:`_model` is
  its reconstructor.
- The Python result classes (``ReaResult``, ``IkResult``, ``RunResult``, ``Demo``,
  ``ScaleResult``) pickle their attributes (numpy arrays, dicts, the model) with the rea
  version beside them (:class:`_Versioned`).
- A ``RunResult``'s native part (the core pipeline result behind ``summary()`` and
  ``save()``) pickles as what those give: the summary dict and the bytes of every file
  ``save()`` writes (:class:`_SavedRun`), so that an unpickled result's ``save(dir)``
  writes the same files byte for byte. The core result itself is not serialisable, and
  freezing its internal layout into pickles would tie them to it.

Every pickle of another rea version is refused with :class:`rea.UnsupportedError` naming
both versions.
"""

from __future__ import annotations

import copy
import os
import shutil
import tempfile
from typing import Any, Dict, Optional, Tuple

from . import _rea

#: The key of the rea version in a pickled object's state.
_VERSION_KEY = "__rea_version__"


def _model(blob: bytes) -> Any:
    """Unpickles a :class:`rea.Model` (the reconstructor of ``Model.__reduce__``)."""
    return _rea.Model._from_pickle(blob)


def _check_version(what: str, version: Any) -> None:
    """Raises :class:`rea.UnsupportedError` unless ``version`` is this rea's."""
    if version != _rea.__version__:
        made = f"rea {version}" if version is not None else "a rea without versioned pickles"
        raise _rea.UnsupportedError(
            f"unsupported: this {what} was pickled by {made}; this is rea {_rea.__version__}, "
            f"which reads only its own pickles: unpickle it with the rea that made it, or make "
            f"it again with rea {_rea.__version__}")


class _Versioned:
    """Pickles ``__dict__`` with the rea version; unpickling another version's state raises
    :class:`rea.UnsupportedError`."""

    def __getstate__(self) -> Dict[str, Any]:
        state = dict(self.__dict__)
        state[_VERSION_KEY] = _rea.__version__
        return state

    def __setstate__(self, state: Dict[str, Any]) -> None:
        state = dict(state)
        _check_version(f"rea.{type(self).__name__}", state.pop(_VERSION_KEY, None))
        # __dict__ directly: also right for frozen dataclasses (ScaleResult).
        self.__dict__.update(state)


def _read_tree(root: str) -> Dict[str, bytes]:
    """Every file under ``root`` as ``{relative path with '/': bytes}``."""
    files: Dict[str, bytes] = {}
    for d, _, names in os.walk(root):
        for n in names:
            p = os.path.join(d, n)
            rel = os.path.relpath(p, root).replace(os.sep, "/")
            with open(p, "rb") as f:
                files[rel] = f.read()
    return dict(sorted(files.items()))


def _write_atomic(path: str, data: bytes) -> None:
    """Writes ``data`` to ``path`` through a temporary file in the same folder and a rename
    (a reader sees the old file or the new one, never a part)."""
    folder = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(path) + ".", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


class _SavedRun(_Versioned):
    """The native part of an unpickled :class:`rea.RunResult`: its ``summary()`` and the
    files its ``save()`` writes (see the module doc)."""

    def __init__(self, summary: Dict[str, Any], files: Optional[Dict[str, bytes]],
                 error: Optional[str], warnings: Any, window: Tuple[int, int]):
        self._summary = summary
        self._files = files
        self._error = error
        self.warnings = list(warnings)
        self.window = tuple(window)

    @classmethod
    def of(cls, native: Any) -> "_SavedRun":
        """The saved form of a native run (itself when it is one already)."""
        if isinstance(native, _SavedRun):
            return native
        tmp = tempfile.mkdtemp(prefix="rea-pickle-")
        try:
            files: Optional[Dict[str, bytes]] = None
            error = None
            try:
                native.save(tmp)
                files = _read_tree(tmp)
            except _rea.NumericalError as e:
                error = str(e)
            return cls(native.summary(), files, error, native.warnings, native.window)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)

    def summary(self) -> Dict[str, Any]:
        return copy.deepcopy(self._summary)

    def save(self, dir: Any) -> None:
        if self._files is None:
            raise _rea.NumericalError(self._error or "the REA simulation diverged")
        root = os.fspath(dir)
        for rel, data in self._files.items():
            path = os.path.join(root, *rel.split("/"))
            os.makedirs(os.path.dirname(path), exist_ok=True)
            _write_atomic(path, data)
