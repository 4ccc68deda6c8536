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
