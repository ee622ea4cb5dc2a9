"""Shared paths and peers of the Python API's tests.

A test that needs a peer (the CLI binary, OpenEXR, usd-core) skips with a
printed reason where it is missing; under MURK_REQUIRE_PEERS=1 (.ci/run)
it fails instead, as the Rust tests do.
"""

import os
import pathlib
import subprocess

import pytest

REPO = pathlib.Path(__file__).resolve().parents[2]
FIXTURES = REPO / "fixtures"


def need(what: str, ok: bool) -> None:
    if ok:
        return
    if os.environ.get("MURK_REQUIRE_PEERS") == "1":
        pytest.fail(f"peer missing under MURK_REQUIRE_PEERS=1: {what}")
    pytest.skip(f"skipped: {what} is missing")


@pytest.fixture(scope="session")
def murk_bin() -> pathlib.Path:
    """The CLI built beside the extension (`cargo build --release`), or MURK_BIN."""
    p = pathlib.Path(os.environ.get("MURK_BIN", REPO / "target" / "release" / "murk"))
    need(f"the murk binary ({p}; build it with cargo build --release)", p.is_file())
    return p


@pytest.fixture(scope="session")
def openexr():
    try:
        import OpenEXR  # noqa: F401
    except ImportError:
        need("the OpenEXR Python package", False)
    import OpenEXR

    return OpenEXR


@pytest.fixture(scope="session")
def pxr_usd():
    try:
        from pxr import Usd  # noqa: F401
    except ImportError:
        need("usd-core (pxr)", False)
    from pxr import Usd

    return Usd


def run_cli(murk_bin, *args, check=True):
    r = subprocess.run([str(murk_bin), "--quiet", *map(str, args)], capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"murk {' '.join(map(str, args))} failed: {r.stderr}")
    return r
