"""Shared fixtures: test components are registered for one test (or module) and removed again."""

import pytest


class Registrations:
    """Test components registered for a while; :meth:`close` removes them again."""

    def __init__(self):
        self.added = []

    def __call__(self, registry, name, config, spec, step, build, summary="test component"):
        registry.register(name, config, spec, step, summary)(build)
        self.added.append((registry, name))

    def close(self):
        for registry, name in self.added:
            registry.unregister(name)


@pytest.fixture
def register():
    """``register(REGISTRY, name, config, spec, step, build)``: a component for this test only."""
    reg = Registrations()
    yield reg
    reg.close()


@pytest.fixture(scope="module")
def register_module():
    """The same for the tests (and module fixtures) of one module."""
    reg = Registrations()
    yield reg
    reg.close()
