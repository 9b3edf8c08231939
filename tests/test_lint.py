"""Linters as tests (as ros2/demos does): ruff over the whole workspace must be clean."""

import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def test_ruff_clean():
    ruff = Path(sys.executable).parent / "ruff"
    paths = [p for p in ("src", "tests", "bench") if (REPO / p).is_dir()]
    result = subprocess.run([str(ruff), "check", "--no-cache", *paths], cwd=REPO,
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_ci_runs_exactly_the_readme_test_command():
    readme = (REPO / "README.md").read_text()
    ci = (REPO / ".ci" / "run").read_text()
    assert "bash scripts/test.sh" in readme.split("\n## ")[0], "the README's second command is the test command"
    assert ci.strip().splitlines()[-1] == "bash scripts/test.sh"
    assert "ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in ci
