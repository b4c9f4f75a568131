"""Paths handed in by CTest (tests/python/CMakeLists.txt) through the
environment. Run by hand without them, the tests that need them are skipped;
under CTest (ALPER_REQUIRE_ALL=1) a missing one is a failure."""
import os
import sys

import pytest

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "python"))


def _required(var, what):
    value = os.environ.get(var)
    if not value:
        message = "%s is not set (%s)" % (var, what)
        if os.environ.get("ALPER_REQUIRE_ALL") == "1":
            pytest.fail(message)
        pytest.skip(message)
    return value


@pytest.fixture(scope="session")
def tiny_dir():
    path = _required("ALPER_TINY_DATASET", "the tiny dataset folder, from `ctest -R fixture/tiny_dataset`")
    if not os.path.isfile(os.path.join(path, "manifest.json")):
        pytest.fail("%s: no manifest.json; build it with `ctest -R fixture/tiny_dataset`" % path)
    return path


@pytest.fixture(scope="session")
def alper_bin():
    return _required("ALPER_BIN", "the built `alper` program")


@pytest.fixture(scope="session")
def dump_pixel_bin():
    return _required("ALPER_DUMP_PIXEL", "the built python_dump_pixel program")
