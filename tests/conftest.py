import os
import sys

sys.path.insert(0, os.path.dirname(__file__))

import pytest  # noqa: E402
from hypothesis import HealthCheck, settings  # noqa: E402

# "ci" (the default) keeps the fuzz and property tests fast; HYPOTHESIS_PROFILE=long runs 100x more
_HEALTH = [HealthCheck.too_slow, HealthCheck.function_scoped_fixture, HealthCheck.data_too_large]
settings.register_profile("ci", max_examples=15, deadline=None, derandomize=True, suppress_health_check=_HEALTH)
settings.register_profile("long", max_examples=1500, deadline=None, suppress_health_check=_HEALTH)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: compiles the kernels from nothing in a fresh process (tens of seconds); "
                                       "-m 'not slow' leaves them out")
    config.addinivalue_line("markers", "soak: the viewer's soak (SHADELAB_SOAK_SECONDS, default 3; CI runs 60)")


@pytest.fixture(scope="module")
def gl():
    """shadelab.gl.backend with its OpenGL context made; the test skips, with the reason, where none
    can be made (no GPU and no Mesa EGL)."""
    from shadelab.errors import ShadelabError
    from shadelab.gl import backend
    try:
        backend.get_context()
    except ShadelabError as e:
        pytest.skip(f"no OpenGL context here: {e}")
    return backend
