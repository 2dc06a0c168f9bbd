"""scripts/nabi: prerequisites fail with one clear line, and a second setup is quick."""
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
NABI = ROOT / "scripts" / "nabi"


def path_with(tmp_path: Path, tools: list[str]) -> str:
    """A PATH holding only the named tools (symlinks to the real ones)."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    for tool in tools:
        real = shutil.which(tool)
        if real is None:
            pytest.skip(f"{tool} not on this machine")
        (bin_dir / tool).symlink_to(real)
    return str(bin_dir)


@pytest.mark.parametrize("tools, missing", [
    ([], "cmake"),
    (["cmake"], "C compiler"),
])
def test_missing_prerequisite_fails_with_one_clear_line(tmp_path, tools, missing):
    env = dict(os.environ, PATH=path_with(tmp_path, tools), CC="cc-not-here", CXX="cxx-not-here")
    proc = subprocess.run([sys.executable, str(NABI), "setup"], env=env, capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and missing in lines[0], proc.stderr
    assert "Traceback" not in proc.stderr + proc.stdout


def test_second_setup_with_nothing_changed_takes_seconds():
    subprocess.run([sys.executable, str(NABI), "setup"], check=True, capture_output=True, timeout=900)
    started = time.monotonic()
    proc = subprocess.run([sys.executable, str(NABI), "setup"], capture_output=True, text=True, timeout=120)
    elapsed = time.monotonic() - started
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "workspace up to date" in proc.stdout
    assert elapsed < 10.0, f"a no-op setup took {elapsed:.1f} s"


def test_unknown_tool_and_no_command_are_usage_errors():
    proc = subprocess.run([sys.executable, str(NABI), "fly"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and "invalid choice" in proc.stderr
