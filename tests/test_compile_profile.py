"""benchmarks/compile_profile.py: the suite's profile is refused where pytest runs without its config, and the merge names split files."""

import importlib.util
import json
import os
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def profile_module():
    spec = importlib.util.spec_from_file_location("compile_profile", os.path.join(REPO, "benchmarks", "compile_profile.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_pytest(directory, *arguments):
    environment = {**os.environ, "PYTHONPATH": REPO, "PYTEST_ADDOPTS": ""}
    return subprocess.run([sys.executable, "-m", "pytest", "-p", "benchmarks.compile_profile", "-p", "no:cacheprovider", *arguments],
                          cwd=directory, env=environment, capture_output=True, text=True, timeout=300)  # fmt: skip


def test_a_profile_without_the_configuration_file_is_refused_and_one_with_it_is_written(tmp_path):
    (tmp_path / "test_one.py").write_text("def test_one():\n    assert 1 + 1 == 2\n")
    out = tmp_path / "profile"
    refused = run_pytest(tmp_path, f"--compile-profile-dir={out}", "test_one.py")
    assert refused.returncode == 4, refused.stderr[-2000:]  # pytest's usage error
    assert "found no configuration file" in refused.stderr and "--compile-profile-dir=DIR" in refused.stderr
    assert not out.exists()
    (tmp_path / "pytest.ini").write_text("[pytest]\n")
    done = run_pytest(tmp_path, f"--compile-profile-dir={out}", "-n", "0", "test_one.py")
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    written = json.loads((out / "main.json").read_text())
    assert written["files"]["test_one.py"]["tests"] == 1


def test_the_merge_adds_the_workers_and_names_a_file_that_ran_on_both(tmp_path):
    workers = {
        "gw0": {"tests/test_a.py": {"tests": 2, "wall_s": 10.0, "compile_s": 4.0}, "tests/test_b.py": {"tests": 1, "wall_s": 3.0}},
        "gw1": {"tests/test_b.py": {"tests": 1, "wall_s": 5.0}, "(collection)": {"compile_s": 1.0}},
    }
    for name, files in workers.items():
        (tmp_path / f"{name}.json").write_text(json.dumps({"pytest_s": 20.0 if name == "gw0" else 25.0, "files": files, "programs": {}}))
    merged = profile_module().merge(str(tmp_path))
    assert merged["pytest_s"] == 25.0
    assert merged["files"]["tests/test_b.py"]["wall_s"] == 8.0 and merged["files"]["tests/test_b.py"]["tests"] == 2
    assert merged["split_files"] == ["tests/test_b.py"]
