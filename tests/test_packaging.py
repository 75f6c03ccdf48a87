"""Installed import names: everything under mjx_dex, no bare tasks/models in site-packages."""

import os
import subprocess
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
IMPORT_CHECK = (
    "import mjx_dex, mjx_dex.tasks, mjx_dex.models.networks, mjx_dex.agents.ppo, mjx_dex.experiments.run;"
    "from importlib import resources;"
    "assert (resources.files('mjx_dex.tasks') / 'assets' / 'hand_block.xml').is_file();"
    "print(mjx_dex.tasks.__file__)"
)


def test_this_environment_imports_the_repository_folders_under_mjx_dex(tmp_path):
    result = subprocess.run([sys.executable, "-c", IMPORT_CHECK], cwd=tmp_path, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip().splitlines()[-1].endswith(os.path.join("tasks", "__init__.py"))


def test_plain_install_maps_folders_under_mjx_dex(tmp_path):
    target = tmp_path / "site"
    install = subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--no-build-isolation", "--target", str(target), REPO],
        capture_output=True, text=True,
    )  # fmt: skip
    assert install.returncode == 0, install.stderr[-2000:]
    installed = set(os.listdir(target))
    assert "mjx_dex" in installed and not {"tasks", "models", "experiments"} & installed
    env = {**os.environ, "PYTHONPATH": str(target)}
    result = subprocess.run([sys.executable, "-c", IMPORT_CHECK], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip().splitlines()[-1].startswith(str(target))


def test_the_commands_run_from_any_directory_without_warp_noise(tmp_path):
    for module, argument in (("mjx_dex.experiments.run", "--list"), ("mjx_dex.experiments.eval", "--help")):
        result = subprocess.run([sys.executable, "-m", module, argument], cwd=tmp_path, capture_output=True, text=True)
        assert result.returncode == 0, result.stderr[-2000:]
        assert "warp" not in (result.stdout + result.stderr).lower()
    assert "quickstart" in subprocess.run([sys.executable, "-m", "mjx_dex.experiments.run", "--list"], cwd=tmp_path,
                                          capture_output=True, text=True).stdout  # fmt: skip
