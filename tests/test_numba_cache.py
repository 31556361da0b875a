"""The one cache mechanism: every kernel's cache stamp carries the project's, so an edit to any
project kernel file invalidates cached code anywhere — in the project, in a plugin, in a file
loaded with --components — while code outside the project also keeps its own file's stamp."""

import importlib.util

from numba.core import caching

import workbench._numba_cache as nc


def _user_function(tmp_path):
    path = tmp_path / "user_kernel.py"
    path.write_text("import numba\n\n@numba.njit(cache=True)\ndef twice(x):\n    return 2 * x\n")
    spec = importlib.util.spec_from_file_location("user_kernel_for_cache_test", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.twice, str(path)


def test_project_locators_come_first():
    names = [c.__name__ for c in caching.CacheImpl._locator_classes]
    assert names[:4] == ["ProjectUserProvidedLocator", "ProjectInTreeLocator",
                         "ProjectUserWideLocator", "ProjectIPythonLocator"]


def test_a_user_kernel_is_stamped_with_the_project_and_its_own_file(tmp_path, monkeypatch):
    fn, path = _user_function(tmp_path)
    loc = nc.ProjectInTreeLocator.from_function(fn.py_func, path)
    own = caching.InTreeCacheLocator.from_function(fn.py_func, path).get_source_stamp()
    assert loc.get_source_stamp() == (nc.project_stamp(), own)
    monkeypatch.setattr(nc, "project_stamp", lambda: b"an edited project")
    assert loc.get_source_stamp() == (b"an edited project", own)  # stale: it recompiles


def test_a_project_kernel_is_stamped_with_the_project():
    from workbench.sim import loop

    fn = loop.run_chunk
    loc = nc.ProjectInTreeLocator.from_function(fn.py_func, loop.__file__)
    assert loc.get_source_stamp() == nc.project_stamp()
