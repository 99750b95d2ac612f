"""Type hints of the native module (the Rust library through PyO3). Use the ``roaguard``
package's classes; these are what they wrap."""

from os import PathLike
from typing import Callable, Dict, List, Optional, Tuple, Union

import numpy as np
import numpy.typing as npt

__version__: str

Shape = Union[None, str, List[List[float]]]

def builtin_names() -> List[str]: ...
def options(options_json: str = "{}") -> str: ...
def certify(
    model: Model,
    shape: Shape = None,
    options_json: str = "{}",
    out: Optional[str] = None,
    progress: Optional[Callable[[Dict[str, object]], None]] = None,
) -> Certificate: ...
def bound(
    model: Model,
    shape: Shape = None,
    sims: int = 10000,
    seed: int = 1,
    progress: Optional[Callable[[int, Optional[float]], None]] = None,
) -> str: ...
def verify(cert: Certificate, model: Model) -> str: ...
def slice_svg(cert: Certificate, model: Model, path: str, beta_upper: Optional[float] = None) -> None: ...

class Model:
    @staticmethod
    def builtin(name: str) -> Model: ...
    @staticmethod
    def load(spec: Union[str, PathLike[str]]) -> Model: ...
    @staticmethod
    def from_toml(text: str, source: str = "<string>") -> Model: ...
    def to_toml(self) -> str: ...
    name: str
    description: str
    states: List[str]
    units: List[str]
    trim: npt.NDArray[np.float64]
    box: Optional[Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]
    fingerprint: int
    degree: int
    def shapes(self) -> List[Tuple[str, npt.NDArray[np.float64]]]: ...
    def linearization(self) -> npt.NDArray[np.float64]: ...
    def field_terms(self) -> List[List[Tuple[float, List[int]]]]: ...
    def field(self, x: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]: ...
    def simulate(
        self, x0: npt.NDArray[np.float64], t_end: float = 20.0, deviation: bool = False
    ) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], str]: ...

class Certificate:
    @staticmethod
    def from_bytes(data: bytes) -> Certificate: ...
    def to_bytes(self) -> bytes: ...
    def save(self, path: Union[str, PathLike[str]]) -> None: ...
    model_name: str
    states: List[str]
    units: List[str]
    trim: npt.NDArray[np.float64]
    transform: npt.NDArray[np.float64]
    shape: npt.NDArray[np.float64]
    gamma: float
    beta: float
    degree: int
    degree_lo: int
    v_coefficients: npt.NDArray[np.float64]
    box: Optional[Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]
    fingerprint: int
    digest: int
    report_json: Optional[str]
    interrupted: bool
    def v_terms(self) -> List[Tuple[float, List[int]]]: ...
    def margins(self) -> List[Tuple[str, float, float]]: ...
    def binding_mismatches(self, model: Model) -> List[str]: ...

class Monitor:
    def __init__(
        self,
        source: Union[Certificate, bytes, str, PathLike[str]],
        fingerprint: Optional[int] = None,
        digest: Optional[int] = None,
        unverified: bool = False,
    ) -> None: ...
    dim: int
    gamma: float
    beta: float
    fingerprint: int
    model_kind: str
    pinned: bool
    leaves_box: bool
    def error_bound(self, f32: bool = False) -> float: ...
    def check(
        self, x: npt.NDArray[np.float64], f32: bool = False, allow_invalid: bool = False
    ) -> Tuple[int, float, float]: ...
    def check_many(
        self, states: npt.NDArray[np.float64], f32: bool = False, allow_invalid: bool = False
    ) -> Tuple[npt.NDArray[np.uint8], npt.NDArray[np.float64], npt.NDArray[np.float64]]: ...

class MonitorSet:
    def __init__(
        self,
        source: Union[bytes, str, PathLike[str]],
        digest: Optional[int] = None,
        unverified: bool = False,
    ) -> None: ...
    dims: int
    pinned: bool
    def __len__(self) -> int: ...
    def check(self, s: List[float], x: List[float], f32: bool = False) -> Tuple[int, float, float]: ...
    def __repr__(self) -> str: ...
