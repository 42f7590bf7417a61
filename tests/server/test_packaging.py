"""The wheel carries the editor and the examples: `pip install .` anywhere gives `cmech serve` its page."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """The project built as a wheel (from a copy of its sources) and installed into a bare target folder."""
    base = tmp_path_factory.mktemp("pkg")
    src = base / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    for name in ("solver", "server", "web", "examples"):
        shutil.copytree(ROOT / name, src / name, ignore=shutil.ignore_patterns("__pycache__"))
    wheels = base / "wheels"
    run = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(wheels), str(src)],
                         capture_output=True, text=True, timeout=300)
    if run.returncode != 0:
        pytest.fail(f"pip wheel failed: {run.stderr[-2000:]}")
    target = base / "site"
    wheel = next(wheels.glob("cmech-*.whl"))
    run = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", str(target),
                          str(wheel)], capture_output=True, text=True, timeout=300)
    if run.returncode != 0:
        pytest.fail(f"pip install failed: {run.stderr[-2000:]}")
    return target


def test_installed_server_finds_its_editor_and_examples(installed, tmp_path):
    probe = ("import server._app as a\n"
             "from fastapi.testclient import TestClient\n"
             "c = TestClient(a.create_app())\n"
             f"assert a.__file__.startswith({str(installed)!r}), a.__file__\n"
             "page = c.get('/')\n"
             "assert page.status_code == 200 and 'main.js' in page.text\n"
             "names = [e['name'] for e in c.get('/api/examples').json()]\n"
             "assert 'ch5_ex2_sixbar' in names, names\n"
             "print('ok')\n")
    env = {"PYTHONPATH": str(installed), "PATH": "/usr/bin:/bin"}
    run = subprocess.run([sys.executable, "-c", probe], cwd=tmp_path, env=env, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0 and run.stdout.strip().endswith("ok"), run.stderr[-3000:]
