"""Typed stubs of the ctrlgraph Python package (docs/python.md)."""

import os
from typing import Any, Callable, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, "os.PathLike[str]"]
_Sets = Union[Mapping[str, Any], Sequence[str], None]

__version__: str

class DiagramError(ValueError):
    """A diagram, scenario or sweep file did not load; str() is the CLI's text."""

    diagnostics: List["Diagnostic"]

class SimulationError(RuntimeError):
    """A run stopped: a signal became NaN or infinite, or a log could not be written."""

class BlockError(SimulationError):
    """A Python block raised or returned a bad value; its exception is the ``__cause__``."""

class InternalError(RuntimeError):
    """A Rust panic (a bug in ctrlgraph), raised instead of aborting."""

class Diagnostic:
    """One problem of a diagram."""

    code: str
    message: str
    file: Optional[str]
    line: Optional[int]
    column: Optional[int]
    hint: Optional[str]
    rendered: str

def validate(path: _Path) -> List[Diagnostic]: ...

class Sim:
    """A diagram stepped tick by tick against its world."""

    @property
    def time(self) -> float: ...
    @property
    def ticks(self) -> int: ...
    @property
    def scenario(self) -> Optional[str]: ...
    @property
    def seed(self) -> int: ...
    @property
    def signals(self) -> Dict[str, int]: ...
    def step(self) -> None: ...
    def run(self, n: int) -> None: ...
    @property
    def tunables(self) -> Dict[str, npt.NDArray[np.float64]]: ...
    def set(self, name: str, value: Union[float, Sequence[float]]) -> npt.NDArray[np.float64]: ...
    def get(self, name: str) -> npt.NDArray[np.float64]: ...
    def signal(self, name: str) -> npt.NDArray[np.float64]: ...
    def trace(self, names: Union[str, Sequence[str]], n: int) -> Dict[str, npt.NDArray[np.float64]]: ...

class Diagram:
    """A loaded, checked diagram."""

    @property
    def name(self) -> str: ...
    @property
    def path(self) -> str: ...
    @property
    def period(self) -> float: ...
    @property
    def blocks(self) -> List[str]: ...
    @property
    def kinds(self) -> List[str]: ...
    @property
    def signals(self) -> Dict[str, int]: ...
    @property
    def sets(self) -> List[str]: ...
    @property
    def seed(self) -> int: ...
    def sim(self, scenario: Optional[_Path] = None, seed: Optional[int] = None) -> Sim: ...
    def run(self, **kwargs: Any) -> "RunResult": ...

def load(path: _Path, set: _Sets = None, seed: int = 0) -> Diagram: ...

class RunResult:
    summary: Dict[str, Any]
    metrics: Dict[str, Any]
    log: Optional[np.ndarray]
    logs: Dict[int, np.ndarray]
    line: str
    out: Optional[str]
    def to_pandas(self) -> Any: ...

def run(
    path: _Path,
    scenario: Optional[_Path] = None,
    runs: int = 1,
    set: _Sets = None,
    duration: Optional[float] = None,
    seed: int = 0,
    out: Optional[_Path] = None,
    probes: Optional[Sequence[str]] = None,
    log: bool = True,
    changes: Optional[_Path] = None,
) -> RunResult: ...

class SweepResult:
    jobs_run: int
    jobs: int
    columns: List[str]
    rows: List[Dict[str, Union[float, str]]]
    csv: str
    meta: Dict[str, Any]
    out: Optional[str]
    def to_pandas(self) -> Any: ...

def sweep(
    file: _Path, shard: Optional[Tuple[int, int]] = None, threads: int = 0, out: Optional[_Path] = None
) -> SweepResult: ...
def reproduce(
    quick: bool = True,
    out: _Path = "runs/reproduce",
    experiment: _Path = "graphs/experiments/paper.ron",
    threads: int = 0,
) -> Dict[str, Any]: ...
def blocks() -> List[Dict[str, Any]]: ...
def nn_info(model: _Path) -> Dict[str, Any]: ...
def register_block(
    name: str,
    inputs: Mapping[str, int],
    outputs: Mapping[str, int],
    output: Callable[[Any, Dict[str, npt.NDArray[np.float64]]], Any],
    params: Optional[Mapping[str, Any]] = None,
    update: Optional[Callable[[Any, Dict[str, npt.NDArray[np.float64]]], None]] = None,
    state: Optional[Dict[str, Any]] = None,
    feedthrough: bool = True,
    doc: str = "",
) -> None: ...
