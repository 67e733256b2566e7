"""Array backends of the engine: numpy (default), CuPy, PyTorch, and array-api-strict for testing.

The model, the integrators and the noise assembly take their array namespace from their inputs
(`namespace`, i.e. ``array_api_compat.array_namespace``), so one code path runs on any library
implementing the array API standard; `resolve` turns a backend name into that namespace, its
FFTs and a device, and `Backend.asarray` / `to_host` move arrays between the host and the device.
Results, checkpoints and files stay numpy arrays on the host.

FFTs (`forward_fft`): one-dimensional transforms along an axis with norm="forward" (docs/numerics.md,
"FFT normalisation"). numpy arrays go through ``scipy.fft`` with its `workers` threads, so the
numpy path is bit-identical to a plain numpy/scipy implementation and keeps its speed; every
other namespace uses its array-API ``fft`` extension (cuFFT for CuPy and CUDA tensors).
Precision: float64 and complex128 throughout, on every backend.

Backend names: ``"numpy"``; ``"cupy"`` (a CUDA device required); ``"torch"`` (CUDA if available,
else the CPU); ``"array_api_strict"`` (the standard's reference namespace on the CPU: a
portability check, slow); ``"auto"``: CuPy if it finds a device, else PyTorch on CUDA, else numpy.
A library that is missing is a ValueError naming what to install.
"""
from __future__ import annotations

import functools
import importlib
from dataclasses import dataclass
from typing import Any

import array_api_compat
import numpy as np
import scipy.fft

__all__ = ["BACKENDS", "Backend", "HostConstants", "complex_from", "device_of", "forward_fft", "namespace",
           "resolve", "run_backend", "to_host"]

_NUMPY_IS_ARRAY_API = np.lib.NumpyVersion(np.__version__) >= "2.0.0"

BACKENDS = ("numpy", "cupy", "torch", "array_api_strict", "auto")

_INSTALL = {
    "cupy": "CuPy (pip install \".[gpu]\" in the checkout, or the cupy-cudaXXx wheel matching the CUDA driver)",
    "torch": "PyTorch (see pytorch.org for the wheel matching the CUDA driver)",
    "array_api_strict": "array-api-strict (pip install array-api-strict)",
}


def namespace(*arrays):
    """The array-API namespace of the arrays (``array_api_compat.array_namespace``), except that
    numpy >= 2, itself an array-API namespace, is returned as numpy: no wrapper call per function."""
    if _NUMPY_IS_ARRAY_API and all(type(a) is np.ndarray for a in arrays):
        return np
    return array_api_compat.array_namespace(*arrays)


def device_of(x):
    """The device of the array x."""
    return array_api_compat.device(x)


def to_host(x) -> np.ndarray:
    """A numpy array on the host with the values of x (x itself if it is one)."""
    if isinstance(x, np.ndarray):
        return x
    if array_api_compat.is_cupy_array(x):
        return x.get()
    if array_api_compat.is_torch_array(x):
        return x.detach().cpu().numpy()
    return np.asarray(x)


def complex_from(re, im):
    """The complex128 array re + i im of real arrays of one namespace (numpy: filled in place,
    without the complex temporaries of the generic expression)."""
    xp = namespace(re, im)
    if array_api_compat.is_numpy_namespace(xp):
        w = np.empty(re.shape, np.complex128)
        w.real, w.imag = re, im
        return w
    w = xp.astype(re, xp.complex128)
    w += im * 1j
    return w


class _ScipyFFT:
    """scipy.fft (pocketfft) for numpy arrays: `workers` threads, `overwrite_x` honoured."""

    scipy = True

    @staticmethod
    def fft(x, axis: int, workers: int = 1, overwrite_x: bool = False):
        return scipy.fft.fft(x, axis=axis, norm="forward", workers=workers, overwrite_x=overwrite_x)

    @staticmethod
    def ifft(x, axis: int, workers: int = 1, overwrite_x: bool = False):
        return scipy.fft.ifft(x, axis=axis, norm="forward", workers=workers, overwrite_x=overwrite_x)

    @staticmethod
    def rfft(x, axis: int, workers: int = 1):
        return scipy.fft.rfft(x, axis=axis, norm="forward", workers=workers)

    @staticmethod
    def irfft(x, n: int, axis: int, workers: int = 1):
        return scipy.fft.irfft(x, n=n, axis=axis, norm="forward", workers=workers)


class _ArrayAPIFFT:
    """The namespace's array-API fft extension (`workers` and `overwrite_x` do not apply)."""

    scipy = False

    def __init__(self, xp):
        if not hasattr(xp, "fft"):
            raise ValueError(f"the array namespace {xp.__name__} has no fft extension")
        self._fft = xp.fft

    def fft(self, x, axis: int, workers: int = 1, overwrite_x: bool = False):
        return self._fft.fft(x, axis=axis, norm="forward")

    def ifft(self, x, axis: int, workers: int = 1, overwrite_x: bool = False):
        return self._fft.ifft(x, axis=axis, norm="forward")

    def rfft(self, x, axis: int, workers: int = 1):
        return self._fft.rfft(x, axis=axis, norm="forward")

    def irfft(self, x, n: int, axis: int, workers: int = 1):
        return self._fft.irfft(x, n=n, axis=axis, norm="forward")


_FFTS: dict = {}


def forward_fft(xp):
    """1-D FFTs along one axis with norm="forward" for arrays of the namespace xp (cached):
    ``fft``, ``ifft``, ``rfft``, ``irfft``; scipy.fft for numpy, xp.fft otherwise."""
    f = _FFTS.get(xp.__name__)
    if f is None:
        f = _FFTS[xp.__name__] = _ScipyFFT() if array_api_compat.is_numpy_namespace(xp) else _ArrayAPIFFT(xp)
    return f


class HostConstants:
    """Constant numpy arrays of an object, copied once to each namespace and device they meet.

    ``consts(xp, device)`` returns a dict of the arrays as xp arrays on device; for numpy it is
    the host arrays themselves (no copy: the numpy path computes with exactly these arrays).
    """

    def __init__(self, **host: np.ndarray):
        self.host = host
        self._copies: dict = {}

    def __call__(self, xp, device) -> dict:
        if array_api_compat.is_numpy_namespace(xp):
            return self.host
        key = (xp.__name__, str(device))
        c = self._copies.get(key)
        if c is None:
            c = self._copies[key] = {k: xp.asarray(v, device=device) for k, v in self.host.items()}
        return c


@dataclass(frozen=True)
class Backend:
    """An array namespace `xp`, its FFTs `fft` and the `device` arrays are created on."""

    name: str
    xp: Any
    device: Any

    @property
    def fft(self):
        """The namespace's 1-D forward-normalised FFTs (`forward_fft`)."""
        return forward_fft(self.xp)

    def asarray(self, a: np.ndarray):
        """The host array a on this backend's device (dtype kept: float64 / complex128); for
        numpy a itself, not a copy."""
        if self.name == "numpy":
            return np.asarray(a)
        return self.xp.asarray(a, device=self.device)

    to_host = staticmethod(to_host)

    def synchronize(self):
        """Wait for the device's queued work (GPU kernels run asynchronously; a no-op on the CPU)."""
        if self.name == "cupy":
            self.device.synchronize()
        elif self.name == "torch" and self.device.type == "cuda":
            importlib.import_module("torch").cuda.synchronize(self.device)


def _import(name: str):
    try:
        return importlib.import_module(name)
    except ImportError:
        raise ValueError(f"backend {name!r} needs {_INSTALL[name]}, which is not installed") from None


def _cupy() -> Backend:
    cp = _import("cupy")
    try:
        ndev = cp.cuda.runtime.getDeviceCount()
    except Exception as e:  # noqa: BLE001 -- CuPy raises its own CUDA errors without a driver
        raise ValueError(f"backend 'cupy': no CUDA device found ({e})") from None
    if ndev < 1:
        raise ValueError("backend 'cupy': no CUDA device found")
    xp = importlib.import_module("array_api_compat.cupy")
    return Backend("cupy", xp, cp.cuda.Device())


def _torch() -> Backend:
    torch = _import("torch")
    xp = importlib.import_module("array_api_compat.torch")
    return Backend("torch", xp, torch.device("cuda" if torch.cuda.is_available() else "cpu"))


def _strict() -> Backend:
    xp = _import("array_api_strict")
    return Backend("array_api_strict", xp, xp.__array_namespace_info__().default_device())


def _numpy() -> Backend:
    return Backend("numpy", namespace(np.empty(0)), "cpu")


def _auto() -> Backend:
    for make in (_cupy, _torch):
        try:
            b = make()
        except ValueError:
            continue
        if str(b.device) != "cpu":
            return b
    return _numpy()


_MAKERS = {"numpy": _numpy, "cupy": _cupy, "torch": _torch, "array_api_strict": _strict, "auto": _auto}


@functools.lru_cache(maxsize=None)
def _resolved(backend: str) -> Backend:
    return _MAKERS[backend]()  # a ValueError is not cached: a library installed later is found


def resolve(backend: str = "numpy") -> Backend:
    """The `Backend` named by `backend`, one of BACKENDS (ValueError if unknown or not installed);
    ``"auto"`` gives the concrete backend it chose (its `name` is never "auto")."""
    if not isinstance(backend, str) or backend not in _MAKERS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    return _resolved(backend)


def run_backend(backend, workers: int = 1) -> str:
    """The concrete backend name a run records (``"auto"`` resolved), after checking that it is
    usable here (ValueError if unknown or not installed). A GPU is driven by one process, so a
    device backend refuses workers > 1 (CUDA state does not survive the fork of a process pool)."""
    b = resolve(backend)
    if workers > 1 and str(b.device) != "cpu" and b.name != "array_api_strict":
        raise ValueError(f"backend {b.name!r} runs on {b.device}: use workers = 1 (one process drives the device)")
    return b.name
