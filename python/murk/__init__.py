"""murk from Python: load, render, info and convert, with AOVs as numpy arrays.

The Rust extension (``murk._murk``) runs the functions ``murk render``,
``murk info`` and ``murk convert`` run, so a script gets the CLI's pixels
and the CLI's file bytes. This module adds what is Python's own: paths of
any kind, ``pxr.Usd.Stage`` objects in memory, warnings through the
``warnings`` module, and ``info`` as a dict.
"""

from __future__ import annotations

import json
import os
import tempfile
import warnings as _warnings
from typing import Any, Callable, Iterable, Optional, Sequence, Tuple, Union

from . import _murk
from ._murk import MurkError, Result, Scene

__all__ = ["MurkError", "Result", "Scene", "load", "render", "info", "convert", "__version__"]
__version__ = _murk.__version__

PathLike = Union[str, "os.PathLike[str]"]


def _roots(asset_root: Union[None, PathLike, Iterable[PathLike]]) -> list:
    if asset_root is None:
        return []
    if isinstance(asset_root, (str, bytes, os.PathLike)):
        return [os.fspath(asset_root)]
    return [os.fspath(r) for r in asset_root]


def _is_stage(src: Any) -> bool:
    return hasattr(src, "GetRootLayer") and hasattr(src, "Export")


class _Flattened:
    """A ``pxr.Usd.Stage`` written, flattened, into a temporary layer.

    ``Stage.Export`` flattens the composed stage, session layer included,
    and anchors its asset paths, so murk reads what the stage shows without
    linking against usd-core. The stage's own folder joins the asset roots:
    its VDBs are read where the stage found them.
    """

    def __init__(self, stage: Any):
        self._dir = tempfile.TemporaryDirectory(prefix="murk-stage-")
        self.path = os.path.join(self._dir.name, "stage.usda")
        if not stage.Export(self.path):
            raise MurkError(f"{self.path}: the stage could not be exported (Usd.Stage.Export failed)")
        layer = stage.GetRootLayer()
        real = getattr(layer, "realPath", "") or ""
        self.roots = [os.path.dirname(os.path.abspath(real))] if real else []

    def close(self) -> None:
        self._dir.cleanup()


def _with_path(src: Any, asset_root, fn):
    """``fn(path, roots)`` with ``src`` as a file path (a stage flattened first)."""
    roots = _roots(asset_root)
    if _is_stage(src):
        flat = _Flattened(src)
        try:
            return fn(flat.path, flat.roots + roots)
        finally:
            flat.close()
    return fn(os.fspath(src), roots)


def load(
    src: Any,
    frame: Optional[float] = None,
    camera: Optional[str] = None,
    asset_root: Union[None, PathLike, Iterable[PathLike]] = None,
    shutter: Optional[Sequence[float]] = None,
) -> Scene:
    """Load a scene file, USD stage (path or ``pxr.Usd.Stage``), grid or glTF as ``murk render`` does.

    ``frame`` is a stage's time code (default: its start) or the number put
    into a scene file's or grid's ``####`` patterns; ``camera`` a stage's
    Camera prim; ``asset_root`` folders assets may be read from besides the
    input's own; ``shutter`` (open, close) in frames from the frame, as
    ``murk render --shutter`` (a stage's time samples are read over it).
    The importer's warnings are issued as ``UserWarning``.
    """
    sh = None if shutter is None else [float(v) for v in shutter]
    if sh is not None and len(sh) != 2:
        raise ValueError(f"shutter: needs 2 numbers OPEN,CLOSE, got {len(sh)}")
    scene = _with_path(
        src,
        asset_root,
        lambda p, roots: _murk.load(p, frame=frame, camera=camera, asset_roots=roots, shutter=sh),
    )
    for w in scene.warnings:
        _warnings.warn(w, stacklevel=2)
    return scene


def _count(name: str, v: Any, low: int) -> Optional[int]:
    """An optional whole-number argument, checked before it crosses into Rust."""
    if v is None:
        return None
    if isinstance(v, bool) or not isinstance(v, int):
        raise TypeError(f"{name}: expected an int, got {type(v).__name__}")
    if v < low:
        raise ValueError(f"{name}: must be at least {low}, got {v}")
    return v


def render(
    scene: Any,
    *,
    spp: Optional[int] = None,
    seed: Optional[int] = None,
    crop: Optional[Sequence[float]] = None,
    aovs: Optional[Sequence[str]] = None,
    threads: Optional[int] = None,
    progress: Optional[Callable[[int, int], Optional[bool]]] = None,
    motion: bool = True,
    motion_vectors: Optional[bool] = None,
) -> Result:
    """Render a ``Scene`` (or anything ``load`` takes) and return its AOVs.

    ``spp`` and ``seed`` default to the scene's (``film.spp``, ``film.seed``,
    0 unless set). ``crop`` is pbrt's crop window (x0, x1, y0, y1 as
    fractions); ``aovs`` keeps only the named AOVs. ``progress(done, total)``
    is called from this thread about every 100 ms with pixels done; a
    ``False`` return, an exception in it, or Ctrl-C stops the render and
    raises (``MurkError``, the exception, ``KeyboardInterrupt``). The GIL is
    released while the render runs. ``motion=False`` closes the shutter on
    the frame, as ``murk render --no-motion`` does; ``motion_vectors=True``
    adds the ``motion`` AOV (u, v in pixels per frame), as
    ``--motion-vectors`` (None: the scene's ``film.motion_vectors``).
    """
    spp = _count("spp", spp, 1)
    seed = _count("seed", seed, 0)
    threads = _count("threads", threads, 1)
    if progress is not None and not callable(progress):
        raise TypeError(f"progress: expected a callable, got {type(progress).__name__}")
    if isinstance(aovs, str):
        raise TypeError("aovs: expected a list of AOV names, got a str")
    c = None if crop is None else [float(v) for v in crop]
    if c is not None and len(c) != 4:
        raise ValueError(f"crop: needs 4 numbers X0,X1,Y0,Y1, got {len(c)}")
    if not isinstance(scene, Scene):
        scene = load(scene)
    return _murk.render(
        scene,
        spp=spp,
        seed=seed,
        crop=c,
        aovs=None if aovs is None else list(aovs),
        threads=threads,
        progress=progress,
        motion=bool(motion),
        motion_vectors=None if motion_vectors is None else bool(motion_vectors),
    )


def info(
    src: Any,
    stats: bool = False,
    frame: Optional[float] = None,
    asset_root: Union[None, PathLike, Iterable[PathLike]] = None,
) -> dict:
    """``murk info --json`` as a dict (``stats``: ``--stats``; ``frame``: a
    stage's time code; ``asset_root``: ``--asset-root``, as for ``load``)."""
    text = _with_path(
        src,
        asset_root,
        lambda p, roots: _murk.info_json(p, stats=stats, frame=frame, asset_roots=roots),
    )
    return json.loads(text)


def convert(
    src: PathLike,
    dst: PathLike,
    frames: Union[None, str, Tuple[int, int]] = None,
    asset_root: Union[None, PathLike, Iterable[PathLike]] = None,
) -> list:
    """``murk convert src dst``: the paths written (a .raw's sidecar included).

    ``frames`` is ``"1001-1100"`` or ``(1001, 1100)`` for a VDB sequence
    written to .usda. Warnings (an empty grid) are issued as ``UserWarning``.
    """
    if isinstance(frames, tuple):
        frames = f"{int(frames[0])}-{int(frames[1])}"
    written, warns = _murk.convert(os.fspath(src), os.fspath(dst), frames=frames, asset_roots=_roots(asset_root))
    for w in warns:
        _warnings.warn(w, stacklevel=2)
    return written
