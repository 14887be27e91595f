"""The compile cache's stamp: every compiled function of semidamp is stamped with the hash
of all of semidamp's compiled modules, so an edit to a helper in one file recompiles the
callers in others that inlined it (Numba alone stamps a function with its own file)."""

import numba as nb

from semidamp.models import compile_cache
from semidamp.models import components as cp
from semidamp.models import damper_kernel as dk


def test_semidamp_s_compiled_functions_carry_the_package_stamp():
    for dispatcher in (cp.friction, dk.motion_columns, dk.rhs.dispatcher):
        locator = dispatcher._cache._impl._locator
        assert isinstance(locator, compile_cache.PackageStampLocator)
        assert locator.get_source_stamp() == compile_cache.package_stamp()
    names = {path.name for path in compile_cache.compiled_modules()}
    assert {"components.py", "damper_kernel.py", "rotor_kernel.py", "integrator.py", "radau.py"} <= names


def test_a_function_outside_semidamp_keeps_numba_s_own_stamp(tmp_path):
    @nb.njit(cache=True)
    def twice(x):  # (this test file is not inside the package)
        return 2.0 * x

    assert not isinstance(twice._cache._impl._locator, compile_cache.PackageStampLocator)


def test_the_stamp_changes_with_any_compiled_module_s_contents(tmp_path, monkeypatch):
    (tmp_path / "models").mkdir()
    helper = tmp_path / "models" / "helper.py"
    caller = tmp_path / "models" / "caller.py"
    plain = tmp_path / "text.py"
    helper.write_text("import numba\n\ndef f(x):\n    return x\n")
    caller.write_text("import numba\n\ndef g(x):\n    return f(x)\n")
    plain.write_text("def words():\n    return 'no compiled code here'\n")
    monkeypatch.setattr(compile_cache, "PACKAGE", tmp_path)

    def stamp():
        monkeypatch.setattr(compile_cache, "_stamp", None)
        return compile_cache.package_stamp()

    first = stamp()
    assert [p.name for p in compile_cache.compiled_modules()] == ["caller.py", "helper.py"]
    plain.write_text("def words():\n    return 'edited'\n")
    assert stamp() == first  # a module without compiled code does not invalidate the cache
    helper.write_text("import numba\n\ndef f(x):\n    return -x\n")  # the helper the caller inlines
    assert stamp() != first
