"""Shared fixtures: the command line built beside the package, for the same-bits check."""

import os
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def rs_train() -> str:
    """The rs-train binary: $EXPTD_BIN, else the workspace's release build."""
    candidates = [os.environ.get("EXPTD_BIN")]
    target = os.environ.get("CARGO_TARGET_DIR", str(ROOT / "target"))
    candidates.append(str(Path(target) / "release" / "rs-train"))
    candidates.append(shutil.which("rs-train"))
    for c in candidates:
        if c and Path(c).is_file():
            return c
    pytest.skip("no rs-train binary (set EXPTD_BIN or build the workspace in release)")
