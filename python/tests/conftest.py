"""Fixtures of the Python package's tests: the scenario files in data/, the
command-line binary and the Rust reference example (built with cargo when
they are not there or stale), and a packing cache of the test's own."""

import os
import shutil
import subprocess
from pathlib import Path

import signal

import pytest

# The Ctrl-C tests raise SIGINT in the main thread (`_thread.interrupt_main`),
# which does nothing when SIGINT is ignored — as it is for a job started in
# the background of a non-interactive shell (`pytest &` in a script): then
# those runs complete, two tests fail and `Simulation.step(10**8)` runs on.
# Python's own handler, whatever the runner inherited.
signal.signal(signal.SIGINT, signal.default_int_handler)

HERE = Path(__file__).resolve().parent
DATA = HERE / "data"
REPO = HERE.parent.parent


@pytest.fixture(autouse=True)
def own_cache(tmp_path_factory, monkeypatch):
    """Keep the user's packing cache out of the tests."""
    monkeypatch.setenv("GRAINS_CACHE", str(tmp_path_factory.mktemp("cache")))


@pytest.fixture(scope="session")
def data():
    """The folder of the test scenarios."""
    return DATA


def _stale(binary: Path, *sources: Path) -> bool:
    """Whether `binary` is missing or older than a Rust source it is built from."""
    if not binary.exists():
        return True
    t = binary.stat().st_mtime
    for s in sources:
        files = s.rglob("*.rs") if s.is_dir() else [s]
        if any(f.stat().st_mtime > t for f in files):
            return True
    return False


def _cargo_build(binary: Path, *targets):
    """Build the given cargo targets in release when `binary` is missing or
    older than grains' sources (.ci/run builds them before pytest)."""
    cargo = shutil.which("cargo")
    if cargo is None or not _stale(binary, REPO / "src", REPO / "examples" / "positions.rs"):
        return
    subprocess.run(
        [cargo, "build", "--release", "--quiet", *targets],
        cwd=REPO,
        check=True,
    )


def _target_dir():
    return Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))


@pytest.fixture(scope="session")
def grains_bin():
    """The `grains` command-line binary ($GRAINS_BIN, else target/release/grains)."""
    if "GRAINS_BIN" in os.environ:
        return Path(os.environ["GRAINS_BIN"])
    p = _target_dir() / "release" / "grains"
    _cargo_build(p, "--bin", "grains")
    if not p.exists():
        pytest.skip("no grains binary (build it with `cargo build --release`)")
    return p


@pytest.fixture(scope="session")
def positions_bin():
    """The Rust reference `examples/positions.rs`, built."""
    p = _target_dir() / "release" / "examples" / "positions"
    _cargo_build(p, "--example", "positions")
    if not p.exists():
        pytest.skip("no positions example (cargo build --release --example positions)")
    return p


@pytest.fixture(scope="session")
def cli_tiny(tmp_path_factory, grains_bin):
    """data/tiny.ron run by the command line (one thread, no packing cache)."""
    out = tmp_path_factory.mktemp("cli") / "tiny"
    subprocess.run(
        [str(grains_bin), "run", str(DATA / "tiny.ron"), "--out", str(out), "--threads", "1", "--no-cache"],
        check=True,
        capture_output=True,
    )
    return out
