"""The GIL is released during computations, and long ones stop on Ctrl-C."""

import signal
import subprocess
import sys
import textwrap
import threading
import time

import numpy as np

from conftest import RIG

# A frequency grid that keeps the FEM frf busy for seconds (hundreds of chunks).
MANY_HZ = np.linspace(1.0, 150.0, 400_000)


def test_other_threads_run_while_frf_computes(rig):
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.001)

    counter = threading.Thread(target=count)
    counter.start()
    started = time.perf_counter()
    rig.frf(MANY_HZ[:100_000], d=1.0, model="fem")
    elapsed = time.perf_counter() - started
    done.set()
    counter.join()
    during = [t for t in ticks if started <= t <= started + elapsed]
    # With the GIL held the counter could not tick at all during the call.
    assert elapsed > 0.05 and len(during) >= 10, (elapsed, len(during))


def test_ctrl_c_interrupts_a_long_frf():
    script = textwrap.dedent(f"""
        import sys, time, numpy as np, tordyn
        rig = tordyn.Model.from_file({str(RIG)!r})
        print("ready", flush=True)
        started = time.perf_counter()
        try:
            rig.frf(np.linspace(1.0, 150.0, 4_000_000), d=1.0, model="fem")
        except KeyboardInterrupt:
            print(f"interrupted after {{time.perf_counter() - started:.2f}} s", flush=True)
            sys.exit(0)
        sys.exit(3)
    """)
    child = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    assert child.stdout.readline().strip() == "ready"
    time.sleep(0.5)
    child.send_signal(signal.SIGINT)
    out, _ = child.communicate(timeout=60)
    assert child.returncode == 0, out
    assert "interrupted" in out
