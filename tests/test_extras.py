"""Slim installs: serving never imports the training extras, and a missing extra says what to install."""

from __future__ import annotations

import subprocess
import sys

import pytest

from vsearch_core.extras import MissingExtra, require


def test_the_server_and_evaluation_import_no_training_extras(tmp_path):
    code = (
        "import sys\n"
        "from server.api.main import create_app\n"
        "from server.core.settings import Settings\n"
        f"create_app(Settings(database_url='sqlite:///{tmp_path}/x.db', data_dir='{tmp_path}'))\n"
        "from vsearch_core.cli import main\n"
        "main(['evaluate', '--env', 'gaussian', '--agent', 'greedy', '--episodes', '2', '--runs', '1', '--json', '--quiet'])\n"
        "print(sorted(m for m in ('matplotlib', 'ray', 'tensorboard', 'pandas', 'pyarrow') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_a_missing_extra_names_its_install_command():
    with pytest.raises(MissingExtra, match=r"pip install 'vsearch\[sweeps\]'"):
        require("a_module_that_is_not_installed", "sweeps", "sweeps")
    assert require("json", "train", "anything").dumps([]) == "[]"
