"""Shared fixtures; the plain helpers they use are in tests/helpers.py."""

from __future__ import annotations

import pytest

from tests.helpers import CYLINDER_SAMPLE, SMALL_SAMPLE, prepared_sample_file


@pytest.fixture
def restore_threads():
    """Put back the thread setting (engine.threads: a count or "auto") a test changes."""
    import numba

    from granulab.engine import threads

    n, setting = numba.get_num_threads(), threads.POLICY.setting
    yield
    threads.use_threads(setting)
    numba.set_num_threads(n)


@pytest.fixture(scope="session")
def sample(tmp_path_factory):
    """The file of the small sample, prepared once for the whole test run."""
    return prepared_sample_file(SMALL_SAMPLE, tmp_path_factory.mktemp("small_sample"), "small.h5")


@pytest.fixture(scope="session")
def cylinder_sample(tmp_path_factory):
    """The file of the small cylindrical sample (helpers.CYLINDER_SAMPLE), prepared once."""
    return prepared_sample_file(CYLINDER_SAMPLE, tmp_path_factory.mktemp("cylinder_sample"), "cylinder.h5")
