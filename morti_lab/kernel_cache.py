"""numba's on-disk cache of morti-lab's kernels, keyed on the source of every kernel module.

numba keys a cached function on its own file alone, so a kernel that calls a kernel of another
module (the compiled loop calls the control tick and the backends' steps) would keep running
the callee's old code after that module was edited. Every kernel module calls :func:`install`
before its first ``@njit(cache=True)``: the cache then stamps each kernel of these modules with
one hash of all of them, and an edit of any kernel module compiles them all anew.
"""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

PACKAGE = Path(__file__).resolve().parent
KERNEL_FILES = tuple(PACKAGE / name for name in (
    "backends/glue.py", "backends/mujoco_kernels.py", "backends/pybullet_kernels.py",
    "backends/rig_kernels.py", "control/kernels.py", "rollout/compiled.py",
))
"""Every module of ``@njit(cache=True)`` kernels: each may call the others' kernels."""

_STAMPS: dict[tuple[Any, ...], bytes] = {}


def kernel_sources_stamp() -> bytes:
    """sha256 over the names and contents of :data:`KERNEL_FILES` (read again when one's
    modification time or size changed)."""
    stats = tuple((path, *_changed(path)) for path in KERNEL_FILES)
    stamp = _STAMPS.get(stats)
    if stamp is None:
        digest = hashlib.sha256()
        for path in KERNEL_FILES:
            digest.update(str(path.relative_to(PACKAGE)).encode())
            digest.update(path.read_bytes())
        stamp = _STAMPS[stats] = digest.digest()
    return stamp


def _changed(path: Path) -> tuple[int, int]:
    """What tells that ``path`` changed: its modification time (ns) and size."""
    stat = path.stat()
    return stat.st_mtime_ns, stat.st_size


def is_kernel_file(py_file: str) -> bool:
    """Whether ``py_file`` is one of :data:`KERNEL_FILES`."""
    try:
        return Path(py_file).resolve() in KERNEL_FILES
    except OSError:
        return False


class _AllKernelSources:
    """A numba cache locator of the kernel modules only, stamped with every kernel module."""

    def get_source_stamp(self) -> bytes:
        return kernel_sources_stamp()

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if not is_kernel_file(py_file):
            return None  # numba's own locators serve everything else
        return super().from_function(py_func, py_file)  # type: ignore[misc]


def install() -> None:
    """Put the kernel modules' locators before numba's own (the same three places: a
    ``NUMBA_CACHE_DIR``, the module's ``__pycache__``, the user's cache folder); calling it
    again changes nothing."""
    from numba.core import caching

    classes = caching.CacheImpl._locator_classes
    if any(issubclass(c, _AllKernelSources) for c in classes):
        return
    ours = []
    for name in ("UserProvidedCacheLocator", "InTreeCacheLocator", "UserWideCacheLocator"):
        base = getattr(caching, name, None) or getattr(caching, f"_{name}")
        ours.append(type(f"Kernel{name}", (_AllKernelSources, base), {}))
    classes[:0] = ours

