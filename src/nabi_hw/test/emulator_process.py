"""Start an emulator CLI as a subprocess and always clean it up (test helper)."""
from __future__ import annotations

import contextlib
import os
import select
import signal
import subprocess
import sys
import time
from pathlib import Path

PKG_ROOT = Path(__file__).resolve().parents[1]


@contextlib.contextmanager
def emulator_process(module: str, *args: str, ready_timeout_s: float = 10.0):
    env = dict(os.environ)
    paths = [str(PKG_ROOT), str(PKG_ROOT.parent / "nabi_msgs")]
    env["PYTHONPATH"] = os.pathsep.join(paths + [env.get("PYTHONPATH", "")])
    proc = subprocess.Popen([sys.executable, "-m", module, *args], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, env=env)
    try:
        deadline = time.monotonic() + ready_timeout_s
        line = b""
        while not line.endswith(b"\n"):
            left = deadline - time.monotonic()
            if left <= 0 or proc.poll() is not None:
                why = proc.stderr.read(4000) if proc.poll() is not None else "timeout"
                raise RuntimeError(f"{module} did not start: {why}")
            r, _, _ = select.select([proc.stdout], [], [], left)
            if r:
                ch = os.read(proc.stdout.fileno(), 1)
                if not ch:
                    continue
                line += ch
        assert line.startswith(b"ready"), line
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)
        proc.stdout.close()
        proc.stderr.close()
