"""The Monte Carlo of Algorithm 1 on Dask distributed, resumable from its JSON-lines file.

Every trial (design i, approach, trial n) is one Dask task; a SLIP-Raibert task depends on the
trajectory-optimised task of the same (i, n) (it takes z0 and l0 from it, section 6.4). The
client appends each record to `trials.jsonl` as it arrives (one line, flushed and fsynced), so
a killed run loses at most the trials in flight; run again with the same --out and it submits
only the trials that have no record. `study.json` holds the StudyConfig, and a resumed run
must match it. Without a scheduler address a LocalCluster of `workers` single-threaded worker
processes runs on this machine; with one, the trials go to that cluster (its workers need this
package importable, e.g. `scripts/nabi exec dask worker ADDR` on each node).
"""
from __future__ import annotations

import json
import os
import sys
import traceback
from pathlib import Path

from nabi_study.core.trial import StudyConfig, TrialSpec, run_trial

TRIALS_FILE = "trials.jsonl"
CONFIG_FILE = "study.json"


class StudyError(Exception):
    """A study cannot start or resume as asked (the message says why)."""


def run_trial_safely(config: StudyConfig, spec: TrialSpec, trajopt_record: dict | None = None) -> dict:
    """run_trial, with an exception turned into a non-converged record that carries it (a
    long run goes on; the summary counts such trials as failed, and `error` names them)."""
    try:
        return run_trial(config, spec, trajopt_record)
    except Exception as exc:  # noqa: BLE001 - recorded, not swallowed
        return {"design_index": spec.design_index, "approach": spec.approach, "trial": spec.trial,
                "converged": False, "cot": None, "status": f"exception: {exc!r}",
                "error": traceback.format_exc(limit=5)}


def load_records(path: Path) -> list[dict]:
    """The records of a trials file; a torn last line (a run killed mid-write) is dropped and
    cut from the file, so that appending goes on cleanly."""
    if not path.exists():
        return []
    text = path.read_text()
    records, good_length = [], 0
    for line in text.splitlines(keepends=True):
        if not line.endswith("\n"):
            break
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            break
        good_length += len(line)
    if good_length != len(text):
        with path.open("r+") as handle:
            handle.truncate(good_length)
    return records


def _check_config(out_dir: Path, config: StudyConfig) -> None:
    path = out_dir / CONFIG_FILE
    if path.exists():
        stored = json.loads(path.read_text())
        if stored != config.to_dict():
            raise StudyError(f"{path} was written by a study with {stored}; this one has "
                             f"{config.to_dict()}: use another --out or the same options")
    else:
        path.write_text(json.dumps(config.to_dict(), indent=2) + "\n")


def _client(workers: int, scheduler: str | None):
    from dask.distributed import Client, LocalCluster
    if scheduler:
        return Client(scheduler), None
    if workers < 1:
        raise StudyError(f"--workers must be >= 1, got {workers}")
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                           dashboard_address=None)
    return Client(cluster), cluster


def run_study(out_dir: Path, designs: int, trials: int, config: StudyConfig = StudyConfig(),
              workers: int = 1, scheduler: str | None = None, progress: bool = True) -> list[dict]:
    """Run (or resume) designs x trials x 2 trials; returns every record of the file."""
    from dask.distributed import as_completed
    from tqdm import tqdm

    if designs < 1 or trials < 1:
        raise StudyError(f"need designs >= 1 and trials >= 1, got {designs} and {trials}")
    out_dir.mkdir(parents=True, exist_ok=True)
    _check_config(out_dir, config)
    path = out_dir / TRIALS_FILE
    records = load_records(path)
    done = {(r["design_index"], r["approach"], r["trial"]): r for r in records}
    wanted = [TrialSpec(i, a, n) for i in range(designs) for n in range(trials) for a in ("TO", "SR")]
    todo = [s for s in wanted if s.key not in done]
    if not todo:
        return records
    client, cluster = _client(workers, scheduler)
    try:
        futures = {}
        for spec in todo:
            if spec.approach == "TO":
                futures[spec.key] = client.submit(run_trial_safely, config, spec, pure=False,
                                                  priority=-spec.design_index)
        for spec in todo:
            if spec.approach == "SR":
                to_key = (spec.design_index, "TO", spec.trial)
                dependency = futures.get(to_key, done.get(to_key))
                futures[spec.key] = client.submit(run_trial_safely, config, spec, dependency,
                                                  pure=False, priority=-spec.design_index)
        bar = tqdm(total=len(wanted), initial=len(wanted) - len(todo), disable=not progress,
                   unit="trial", desc="energetics", file=sys.stderr)
        with path.open("a") as handle:
            for future in as_completed(list(futures.values())):
                record = future.result()
                handle.write(json.dumps(record) + "\n")
                handle.flush()
                os.fsync(handle.fileno())
                records.append(record)
                bar.update(1)
                converged = sum(bool(r.get("converged")) for r in records)
                bar.set_postfix(converged=converged)
        bar.close()
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return records

