"""The ``shell-adhesion`` entry point: version, and one-line refusals."""
from __future__ import annotations

import subprocess
import sys
from importlib.metadata import PackageNotFoundError, version

import pytest

from studies.cli.main import package_version


def test_version_comes_from_the_package_metadata():
    try:
        expected = version("shell-adhesion")
    except PackageNotFoundError:
        pytest.skip("shell-adhesion is not installed (no package metadata)")
    p = subprocess.run([sys.executable, "-m", "studies.cli.main", "--version"], capture_output=True, text=True,
                       timeout=60)
    assert p.returncode == 0
    assert p.stdout.strip() == f"shell-adhesion {expected}"
    assert package_version() == expected
