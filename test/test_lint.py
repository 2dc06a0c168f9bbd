"""The whole tree passes the project's lint: ruff with pycodestyle, pyflakes and pydocstyle
(pep257) as `ruff.toml` at the root configures them (what is left out there, and why). Run the
same by hand with `scripts/nabi exec ruff check`; `--fix` repairs what it can."""
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ruff_finds_nothing():
    proc = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--output-format", "concise",
                           str(ROOT)], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, f"ruff check found:\n{proc.stdout}{proc.stderr}"


def test_ruff_can_fail(tmp_path):
    """The lint is live: an unused import and an undefined name in a file under its
    configuration are reported."""
    bad = tmp_path / "bad.py"
    bad.write_text('"""A module."""\nimport os\n\nprint(undefined_name)\n')
    proc = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--config",
                           str(ROOT / "ruff.toml"), "--output-format", "concise", str(bad)],
                          cwd=tmp_path, capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1
    assert "F401" in proc.stdout and "F821" in proc.stdout
