"""The compile cache's freshness: one stamp for all of semidamp's compiled code.

Numba keys a cached function by the contents of its own source file only. semidamp's
compiled functions inline helpers from other files (the damper's kernels inline the
components', the blade's the damper's), so an edit to a helper left its callers' cached
machine code as it was: measured, a sign flipped in ``damper_kernel.motion_columns`` left the
blade's cached Jacobian unchanged, and the test of that Jacobian passed. A checkout updated
by ``git pull`` under an editable install would have run such stale code silently.

Every compiled function of semidamp is stamped instead with the hash of all of semidamp's
modules that hold compiled code: an edit to any of them recompiles them all, as a cold cache
does, and no cached code outlives the sources it was compiled from. Where the cache is kept
does not change (``NUMBA_CACHE_DIR``, else next to the sources). Importing this module
installs the stamp; :mod:`semidamp.models.kernels` imports it before any function is compiled.
"""

from __future__ import annotations

import hashlib
import pathlib

from numba.core import caching

#: semidamp's own directory: the functions whose files lie inside it get the package stamp.
PACKAGE = pathlib.Path(__file__).resolve().parents[1]

_stamp: str | None = None


def compiled_modules() -> list[pathlib.Path]:
    """semidamp's modules that hold compiled code (those that use Numba), sorted."""
    return sorted(path for path in PACKAGE.rglob("*.py") if b"numba" in path.read_bytes())


def package_stamp() -> str:
    """The hash of every compiled module's path and contents (computed once a process: about
    a millisecond)."""
    global _stamp
    if _stamp is None:
        digest = hashlib.sha256()
        for path in compiled_modules():
            digest.update(path.relative_to(PACKAGE).as_posix().encode())
            digest.update(hashlib.sha256(path.read_bytes()).digest())
        _stamp = digest.hexdigest()
    return _stamp


class PackageStampLocator(caching._CacheLocator):
    """Numba's own locator for a function of semidamp (where its cache lives), with the
    package's stamp in place of its file's."""

    #: the locators Numba would try, in its order
    standard: tuple = ()

    def __init__(self, inner: caching._CacheLocator) -> None:
        self._inner = inner

    def ensure_cache_path(self) -> None:
        self._inner.ensure_cache_path()

    def get_cache_path(self) -> str:
        return self._inner.get_cache_path()

    def get_source_stamp(self) -> str:
        return package_stamp()

    def get_disambiguator(self) -> str:
        return self._inner.get_disambiguator()

    @classmethod
    def from_function(cls, py_func, py_file):
        try:
            inside = pathlib.Path(py_file).resolve().is_relative_to(PACKAGE)
        except OSError:
            inside = False
        if not inside:
            return None
        for locator in cls.standard:
            inner = locator.from_function(py_func, py_file)
            if inner is not None:
                return cls(inner)
        return None


def install() -> None:
    """Put :class:`PackageStampLocator` first in Numba's list of cache locators (once). The
    list is Numba's class attribute ``CacheImpl._locator_classes`` (``_CacheImpl`` in older
    releases)."""
    impl = getattr(caching, "CacheImpl", None) or caching._CacheImpl
    locators = impl._locator_classes
    if PackageStampLocator not in locators:
        PackageStampLocator.standard = tuple(locators)
        locators.insert(0, PackageStampLocator)


install()
