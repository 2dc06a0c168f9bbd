"""The energetics study end to end on real solves: a LocalCluster, the JSON-lines file, resume
after a torn write, the statistics and the figures (2 designs x 2 trials x 2 approaches)."""
import json

import pytest

from nabi_study import energetics_cli
from nabi_study.core.trial import StudyConfig
from nabi_study.montecarlo import TRIALS_FILE, StudyError, load_records, run_study

CONFIG = StudyConfig(seed=0, mesh_intervals=4, sr_max_iter=30)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("energetics")
    records = run_study(out, designs=2, trials=2, config=CONFIG, workers=1, progress=False)
    return out, records


def test_every_trial_has_one_record(study):
    out, records = study
    keys = [(r["design_index"], r["approach"], r["trial"]) for r in records]
    assert sorted(keys) == sorted({(i, a, n) for i in range(2) for a in ("TO", "SR")
                                   for n in range(2)})
    assert load_records(out / TRIALS_FILE) == records  # what came back is what was written
    for r in records:
        assert "error" not in r, r.get("error")
        assert set(r) >= {"converged", "cot", "solve_time_s", "status", "solution", "seed"}
        assert (r["cot"] is not None) == r["converged"]
    assert sum(r["converged"] for r in records if r["approach"] == "TO") >= 1


def test_slip_raibert_takes_apex_and_leg_length_from_the_paired_trajopt_trial(study):
    _, records = study
    by_key = {(r["design_index"], r["approach"], r["trial"]): r for r in records}
    for (i, approach, n), r in by_key.items():
        if approach != "SR":
            continue
        to = by_key[(i, "TO", n)]
        assert r["solution"]["z0_l0_from_trajopt"] == to["converged"]
        if to["converged"]:
            assert r["solution"]["z0_m"] == to["solution"]["apex_com_height_m"]


def test_a_torn_file_resumes_with_only_the_missing_trials(study, tmp_path):
    out, records = study
    kept = records[:6]
    (tmp_path / "study.json").write_text((out / "study.json").read_text())
    text = "".join(json.dumps(r) + "\n" for r in kept) + json.dumps(records[6])[:40]
    (tmp_path / TRIALS_FILE).write_text(text)
    resumed = run_study(tmp_path, designs=2, trials=2, config=CONFIG, workers=1, progress=False)
    assert resumed[:6] == kept
    assert len(resumed) == 8
    again = {(r["design_index"], r["approach"], r["trial"]): r for r in resumed[6:]}
    for r in records[6:]:  # the re-run trials give the same results (seeded)
        other = again[(r["design_index"], r["approach"], r["trial"])]
        assert other["converged"] == r["converged"]
        assert other["cot"] == pytest.approx(r["cot"], rel=1e-6) if r["converged"] else True
    with pytest.raises(StudyError, match="study.json"):
        run_study(tmp_path, 2, 2, StudyConfig(seed=1, mesh_intervals=4), progress=False)


def test_analysis_writes_summary_and_figures(study, capsys):
    out, _ = study
    code = energetics_cli.main(["--designs", "2", "--trials", "2", "--out", str(out),
                                "--mesh-intervals", "4", "--sr-max-iter", "30", "--analyse-only"])
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["trials"]["TO"]["total"] == 4 and summary["trials"]["SR"]["total"] == 4
    for name in ("fig_6_4_cot_per_design.png", "fig_6_6_example_step.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert "trials converged" in capsys.readouterr().out
