"""The Python package against openTorsion 0.3.2 in one Python process (issue 15 item 5):
`model.frf` on the 400-element shaft x 200 frequencies and `model.modes` on it, both timed
with time.perf_counter around the whole call (model already loaded; openTorsion assembles its
model inside the call, as bench/peer/peer.py times it). Results are checked to agree first.

    target/python/venv/bin/pip install opentorsion==0.3.2   # after scripts/setup-python.sh
    target/python/venv/bin/python bench/peer/python_bench.py [--repeat N]
"""

import argparse
import pathlib
import statistics
import sys
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import peer  # noqa: E402  (the openTorsion side: the same conversion as the CLI benchmark)

import tordyn  # noqa: E402


def median_s(repeat, work):
    times, result = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        result = work()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), result


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=7)
    a = p.parse_args()
    path = HERE / "shaft-400.toml"
    model = tordyn.Model.from_file(path)
    c = peer.chain(str(path))
    f = [10.0 + 20.0 * i for i in range(200)]
    rows = []

    t_td, h_td = median_s(a.repeat, lambda: model.frf(f, input="a", sensor="angle-b", model="fem"))
    t_ot, h_ot = median_s(a.repeat, lambda: peer.peer_frf(c, "a", "angle-b", f))
    # Reason: as in peer.py, the dense inverse loses ~cond * 1e-16 near the resonances.
    rel = np.max(np.abs(np.abs(h_td) - h_ot) / h_ot)
    peer.check("frf (400 elements x 200)", rel < 1e-6, f"max relative difference {rel:.1e} (tolerance 1e-6)")
    rows.append(("model.frf, 400 elements x 200 frequencies", t_td, t_ot))

    t_td, m_td = median_s(a.repeat, lambda: model.modes(model="fem", count=10))
    t_ot, f_ot = median_s(a.repeat, lambda: peer.peer_modes(c, 10))
    f_td = m_td["frequency_hz"]
    rel = np.max(np.abs(f_td[1:] - f_ot[1:]) / f_td[1:])
    peer.check("modes (400-element shaft)", rel < 1e-8, f"max relative difference {rel:.1e} (tolerance 1e-8)")
    rows.append(("model.modes, lowest 10, 400-element shaft", t_td, t_ot))

    print(f"\nmedian of {a.repeat} runs in one Python process, wall seconds")
    print(f"{'workload':<44} {'tordyn':>10} {'openTorsion':>12} {'ratio':>8}")
    for name, t1, t2 in rows:
        print(f"{name:<44} {t1:>10.3e} {t2:>12.3e} {t2 / t1:>7.0f}x")


if __name__ == "__main__":
    main()
