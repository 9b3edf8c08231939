"""`ros2 run` / `ros2 pkg executables` / `ros2 launch` after the setup: the venv is an ament prefix.

ros2cli is not installable here, so this reads the ament index the way it does (ros2pkg.api.get_executable_paths:
`ament_index_python.get_package_prefix(pkg)`, then every executable file under `<prefix>/lib/<pkg>/`) and runs
what it finds. The environment is the one `.venv/setup.bash` (written by scripts/setup.sh) gives.
"""

from __future__ import annotations

import os
import subprocess
import sys
from importlib.metadata import distribution
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PREFIX = Path(sys.prefix)
PYTHON_PACKAGES = ("uas_sim", "uas_controller", "uas_planner", "uas_reach", "uas_bringup")
NO_HELP = {"uas-demo"}  # runs its demo whatever the arguments (uas_sim/demo.py): checked by its shape only


def setup_bash_environment() -> dict[str, str]:
    """The environment after `source .venv/setup.bash` (from a shell, as a user gets it)."""
    out = subprocess.run(["bash", "-c", f"source {PREFIX / 'setup.bash'} && env -0"], capture_output=True,
                         check=True, env={k: v for k, v in os.environ.items() if k != "AMENT_PREFIX_PATH"}).stdout
    return dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)


@pytest.fixture(scope="module")
def ament_env() -> dict[str, str]:
    env = setup_bash_environment()
    assert env["AMENT_PREFIX_PATH"].split(os.pathsep)[0] == str(PREFIX)
    assert env["VIRTUAL_ENV"] == str(PREFIX)
    return env


def executable_paths(package: str, env: dict[str, str]) -> list[Path]:
    """ros2pkg.api.get_executable_paths, run against `env`'s AMENT_PREFIX_PATH."""
    code = ("import os, sys\nfrom ament_index_python import get_package_prefix\n"
            "base = os.path.join(get_package_prefix(sys.argv[1]), 'lib', sys.argv[1])\n"
            "for d, dirs, files in os.walk(base):\n"
            "    dirs[:] = sorted(x for x in dirs if not x.startswith('.'))\n"
            "    for f in sorted(files):\n"
            "        p = os.path.join(d, f)\n"
            "        if os.access(p, os.X_OK):\n"
            "            print(p)\n")
    out = subprocess.run([sys.executable, "-c", code, package], env=env, capture_output=True, text=True,
                         check=True).stdout
    return [Path(line) for line in out.splitlines()]


def test_ros2_pkg_list_finds_every_package_in_the_venv_prefix(ament_env):
    code = ("from ament_index_python import get_packages_with_prefixes\n"
            "print('\\n'.join(f'{k} {v}' for k, v in get_packages_with_prefixes().items()))")
    out = subprocess.run([sys.executable, "-c", code], env=ament_env, capture_output=True, text=True, check=True)
    found = dict(line.split(" ", 1) for line in out.stdout.splitlines())
    for package in (*PYTHON_PACKAGES, "uas_msgs"):
        assert found.get(package) == str(PREFIX), f"{package} not in the ament index of {PREFIX}"
        assert (PREFIX / "share" / package / "package.xml").is_file()  # ros2 pkg xml


@pytest.mark.parametrize("package", PYTHON_PACKAGES)
def test_ros2_pkg_executables_lists_every_console_script_and_each_runs(package, ament_env):
    entry_points = {ep.name: ep.value for ep in distribution(package).entry_points.select(group="console_scripts")}
    paths = executable_paths(package, ament_env)
    assert sorted(p.name for p in paths) == sorted(entry_points)
    ran: set[str] = set()
    for path in paths:
        text = path.read_text()
        first = text.splitlines()[0]   # the venv's interpreter (not the caller's), SIGINT blocked until the try
        assert first.startswith("#!") and first.endswith(f" {PREFIX / 'bin' / 'python'}"), first
        module, func = entry_points[path.name].split(":")
        assert f"from {module} import {func}" in text
        if entry_points[path.name] in ran or path.name in NO_HELP:  # a uas-* alias of a *_node: run once
            continue
        ran.add(entry_points[path.name])
        done = subprocess.run([str(path), "--help"], env=ament_env, capture_output=True, text=True, timeout=120)
        assert done.returncode == 0, f"{path} --help: {done.stderr[-2000:]}"
        assert "usage" in done.stdout.lower(), done.stdout


def test_data_files_are_in_share(ament_env):
    share = PREFIX / "share"
    assert sorted(p.name for p in (share / "uas_bringup" / "launch").glob("*.launch.py")) == sorted(
        f"{s.stem}.launch.py" for s in (ROOT / "src/uas_bringup/uas_bringup/scenarios").glob("*.yaml"))
    assert (share / "uas_sim" / "config" / "fastdds.xml").is_file()
    for package in ("uas_controller", "uas_planner", "uas_reach"):
        assert list((share / package / "config").glob("*.yaml")), package
