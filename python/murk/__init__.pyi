import os
from typing import Any, Callable, Iterable, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

PathLike = Union[str, os.PathLike[str]]
__version__: str

class MurkError(Exception): ...

class Scene:
    @property
    def path(self) -> str: ...
    @property
    def width(self) -> int: ...
    @property
    def height(self) -> int: ...
    @property
    def spp(self) -> int: ...
    @property
    def seed(self) -> int: ...
    @property
    def warnings(self) -> list[str]: ...
    @property
    def notes(self) -> list[str]: ...

class Result:
    def __getitem__(self, name: str) -> npt.NDArray[np.float32]: ...
    def __contains__(self, name: str) -> bool: ...
    def keys(self) -> list[str]: ...
    @property
    def aovs(self) -> list[str]: ...
    @property
    def stats(self) -> dict[str, Any]: ...
    def write_exr(self, path: PathLike, half: bool = False) -> None: ...

def load(
    src: Any,
    frame: Optional[float] = None,
    camera: Optional[str] = None,
    asset_root: Union[None, PathLike, Iterable[PathLike]] = None,
    shutter: Optional[Sequence[float]] = None,
) -> Scene: ...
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
) -> Result: ...
def info(
    src: Any,
    stats: bool = False,
    frame: Optional[float] = None,
    asset_root: Union[None, PathLike, Iterable[PathLike]] = None,
) -> dict[str, Any]: ...
def convert(
    src: PathLike,
    dst: PathLike,
    frames: Union[None, str, Tuple[int, int]] = None,
    asset_root: Union[None, PathLike, Iterable[PathLike]] = None,
) -> list[str]: ...
