"""examples/design_study.py: the merged output does not depend on the number of workers or
partitions (each sample is seeded from its index)."""

import subprocess
import sys

from conftest import ROOT

STUDY = ROOT / "examples" / "design_study.py"
FILES = ["samples.csv", "summary.json", "reduction_vs_ring_inertia.svg",
         "reduction_vs_position.svg", "reduction_spread.svg"]


def run(out, workers, partitions):
    done = subprocess.run(
        [sys.executable, str(STUDY), "--samples", "16", "--workers", str(workers),
         "--partitions", str(partitions), "--out", str(out)],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_one_and_four_workers_write_identical_files(tmp_path):
    one = run(tmp_path / "one", workers=1, partitions=1)
    four = run(tmp_path / "four", workers=4, partitions=5)
    assert "on 1 workers, 1 partitions" in one and "on 4 workers, 5 partitions" in four
    for name in FILES:
        a, b = (tmp_path / d / name for d in ("one", "four"))
        assert a.read_bytes() == b.read_bytes(), name
    rows = (tmp_path / "one" / "samples.csv").read_text().splitlines()
    assert len(rows) == 17
    # Every train got an optimum that beats or equals the passive train.
    header = rows[0].split(",")
    status, reduction = header.index("status"), header.index("reduction")
    for row in rows[1:]:
        cells = row.split(",")
        assert cells[status] == "ok" and float(cells[reduction]) >= 1.0


def test_refuses_to_replace_files_it_did_not_write(tmp_path):
    (tmp_path / "samples.csv").write_text("my data\n")
    done = subprocess.run([sys.executable, str(STUDY), "--samples", "2", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 2 and "not written by this study" in done.stderr
    assert (tmp_path / "samples.csv").read_text() == "my data\n"


def test_the_varied_parameters_come_from_the_model(tmp_path):
    # Another train than the lab rig: its own damper, stations and ring inertia are varied
    # (the script varied the lab rig's names on any --model before, and exited 0).
    done = subprocess.run(
        [sys.executable, str(STUDY), "--model", str(ROOT / "examples" / "ship-propulsion.toml"),
         "--samples", "6", "--workers", "1", "--out", str(tmp_path / "ship")],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 0, done.stderr
    import json

    summary = json.loads((tmp_path / "ship" / "summary.json").read_text())
    assert summary["varied"] == {
        "engine-damper": {"stations": ["damper-hub", "engine"], "ring_inertia_kg_m2": [20.0, 80.0]}
    }
    assert summary["failed"] == 0 and summary["reduction"]["min"] >= 1.0
    header = (tmp_path / "ship" / "samples.csv").read_text().splitlines()[0]
    assert "station_engine-damper" in header and "MR-damper-1" not in header
    # A model without a damper has nothing to vary: refused.
    text = (ROOT / "examples" / "den-hartog.toml").read_text()
    bare = text[: text.index("[[characteristic]]")]
    (tmp_path / "bare.toml").write_text(bare)
    done = subprocess.run(
        [sys.executable, str(STUDY), "--model", str(tmp_path / "bare.toml"), "--samples", "2",
         "--workers", "1", "--out", str(tmp_path / "bare")],
        capture_output=True, text=True, timeout=600,
    )
    assert done.returncode == 2 and "no [[damper]]" in done.stderr, done.stderr
    assert not (tmp_path / "bare").exists()


def test_without_dask_the_study_names_the_install_and_writes_nothing(tmp_path):
    # Issue 33 item 4: a missing Dask is a usage error naming the install, not a traceback.
    out = tmp_path / "out"
    hide = ("import sys, runpy; sys.modules['dask'] = None; sys.modules['dask.distributed'] = None;"
            f" sys.argv = ['design_study.py', '--samples', '2', '--out', {str(out)!r}];"
            f" runpy.run_path({str(STUDY)!r}, run_name='__main__')")
    done = subprocess.run([sys.executable, "-c", hide], capture_output=True, text=True,
                          timeout=600)
    assert done.returncode == 2, done.stderr
    assert 'pip install "dask[distributed]"' in done.stderr and "Traceback" not in done.stderr
    assert not out.exists()
