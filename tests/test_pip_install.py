"""`pip install .` in a new virtual environment builds the native solver for this machine and
installs a working library (no make, no Blender); the transport tests then pass against it."""
import os
import subprocess
import sys

import pytest

from helpers import ROOT

TEST_DEPS = ["pytest", "hypothesis", "POT", "numpy", "scipy", "OpenEXR"]


def test_pip_install_builds_the_solver_and_the_transport_tests_pass(tmp_path):
    venv = tmp_path / "venv"
    subprocess.run([getattr(sys, "_base_executable", sys.executable), "-m", "venv", str(venv)], check=True)
    py = str(venv / "bin" / "python")
    # A library user's environment: no bpy, so not CI's rule that bpy must import.
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "VIRTUAL_ENV")) and k != "CI"}
    # Versions pinned like the test environments (requirements-py3xx.txt).
    pins = {line.split("==")[0].lower(): line.strip() for line in
            open(os.path.join(ROOT, f"requirements-py{sys.version_info[0]}{sys.version_info[1]}.txt"))
            if "==" in line and not line.startswith("#")}
    deps = [pins.get(name.lower(), name) for name in TEST_DEPS]
    subprocess.run([py, "-m", "pip", "install", "-q", *deps], check=True, env=env, capture_output=True)
    proc = subprocess.run([py, "-m", "pip", "install", "-q", ROOT], env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    check = subprocess.run([py, "-c", "import displacement_interpolation_native as n, displacement_interpolation as d;"
                            "print(n.library_path()); print(d.__file__)"], env=env, capture_output=True, text=True,
                           cwd=str(tmp_path))
    lib, pkg = check.stdout.split()
    assert lib.startswith(str(venv)) and pkg.startswith(str(venv)), check.stdout + check.stderr
    tests = [os.path.join(ROOT, "tests", name) for name in ("test_transport.py", "test_transport_fuzz.py")]
    run = subprocess.run([py, "-m", "pytest", "-q", "-p", "no:cacheprovider", *tests], env=env, capture_output=True,
                         text=True, cwd=str(tmp_path), timeout=900)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]
    assert " passed" in run.stdout.splitlines()[-1] and "skipped" not in run.stdout.splitlines()[-1]
    # This environment has no bpy: in CI (CI=true) that fails the run instead of skipping tests.
    ci = subprocess.run([py, "-m", "pytest", "-q", "-p", "no:cacheprovider", tests[0]], env=dict(env, CI="true"),
                        capture_output=True, text=True, cwd=str(tmp_path), timeout=300)
    assert ci.returncode != 0 and "bpy cannot be imported" in ci.stdout + ci.stderr
