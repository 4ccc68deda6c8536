"""tordyn against openTorsion 0.3.2 on the same models, in one run (bench/peer/run.sh).

Each workload is computed by `tordyn bench` (in-process timing, median of --repeat runs) and by
openTorsion (the same median of time.perf_counter around model assembly and the solve). The
openTorsion model is built from the same TOML file (a restricted subset of tordyn's format:
stations in chain order, rigid bodies, couplings with stiffness and retardation, shafts with a
diameter), so both programs solve the same matrices. The results are compared before any time
is printed; a disagreement beyond the stated tolerance stops the script with exit code 1.

openTorsion's unit traps, handled here: Shaft(L=, odl=, idl=) take MILLIMETRES (it multiplies by
1e-3) while k, I, c, G, rho are SI; Shaft(k=...) with I=0 is a massless spring; the shaft
element's damping c is an element coefficient (tordyn's Voigt tau times the element stiffness);
undamped_modal_analysis() returns omega^2 (rad^2/s^2), unsorted and complex; ss_response() takes
rad/s and returns angles; dsim()'s torque states are S q + D q' = k (theta_l - theta_r) +
c (speed_l - speed_r), the opposite sign of tordyn's k (theta_to - theta_from).
"""

import argparse
import json
import math
import statistics
import subprocess
import sys
import time
import tomllib

import numpy as np
import opentorsion as ot


def chain(path):
    """The model as (nodes, elements, disks, loads, sensors, mesh info) for openTorsion."""
    with open(path, "rb") as f:
        m = tomllib.load(f)
    allowed = {"model", "mesh", "material", "station", "shaft", "coupling", "rigid_body",
               "load", "sensor"}
    extra = set(m) - allowed
    if extra:
        sys.exit(f"{path}: peer.py converts only {sorted(allowed)}, found {sorted(extra)}")
    stations = [s["name"] for s in m["station"]]
    mesh = m.get("mesh", {})
    max_len = mesh.get("max_element_length_m", 0.05)
    per_segment = mesh.get("elements_per_segment", 4)
    if mesh.get("mass", "consistent") != "consistent":
        sys.exit("peer.py: openTorsion has consistent shaft mass only")
    materials = {x["name"]: x for x in m.get("material", [])}
    segments = [("shaft", e) for e in m.get("shaft", [])] + [("coupling", e) for e in m.get("coupling", [])]
    segments.sort(key=lambda p: stations.index(p[1]["from"]))
    node_of = {stations[0]: 0}
    shafts, element_dofs = [], {}
    node = 0
    for kind, e in segments:
        if node_of.get(e["from"]) != node or stations.index(e["to"]) != stations.index(e["from"]) + 1:
            sys.exit(f"peer.py: {e['name']} must join consecutive stations in the listed order")
        tau = e.get("retardation_time_s", 0.0)
        if kind == "coupling":
            k = e["stiffness_nm_per_rad"]
            c = tau * k + e.get("damping_nms_per_rad", 0.0)
            shafts.append(ot.Shaft(node, node + 1, k=k, I=0.0, c=c))
            element_dofs[e["name"]] = [(node, node + 1, k, c)]
            node += 1
        else:
            mat = materials[e["material"]]
            length, d_o = e["length_m"], e["outer_diameter_m"]
            d_i = e.get("inner_diameter_m", 0.0)
            n = max(math.ceil(length / max_len - 1e-12), per_segment)
            g, rho = mat["shear_modulus_pa"], mat["density_kg_m3"]
            j = math.pi * (d_o**4 - d_i**4) / 32.0
            k = g * j / (length / n)
            element_dofs[e["name"]] = []
            for _ in range(n):
                # Millimetres: openTorsion multiplies L, odl, idl by 1e-3.
                shafts.append(ot.Shaft(node, node + 1, L=length / n * 1e3, odl=d_o * 1e3,
                                       idl=d_i * 1e3, G=g, rho=rho, c=tau * k))
                element_dofs[e["name"]].append((node, node + 1, k, tau * k))
                node += 1
        node_of[e["to"]] = node
    disks = [ot.Disk(node_of[b["station"]], b["inertia_kg_m2"]) for b in m.get("rigid_body", [])]
    loads = []
    for load in m.get("load", []):
        if load["kind"] != "constant":
            sys.exit("peer.py: only constant loads are converted")
        loads.append((node_of[load["station"]], load.get("torque_nm", 0.0)))
    sensors = {}
    for s in m.get("sensor", []):
        if s["kind"] == "torque":
            dofs = element_dofs[s["element"]]
            if len(dofs) != 1:
                sys.exit("peer.py: torque sensors only in couplings")
            sensors[s["name"]] = ("torque", dofs[0])
        else:
            sensors[s["name"]] = (s["kind"], node_of[s["station"]])
    return {"shafts": shafts, "disks": disks, "node_of": node_of, "loads": loads,
            "sensors": sensors, "dofs": node + 1}


def assembly(c):
    return ot.Assembly(c["shafts"], disk_elements=c["disks"] or None)


def timed(repeat, work, budget_s):
    """Median wall and CPU (whole process: BLAS threads included) times, s, of up to `repeat`
    runs (fewer once `budget_s` is spent, at least one), the number of runs and the result."""
    walls, cpus, result = [], [], None
    for _ in range(repeat):
        w0, c0 = time.perf_counter(), time.process_time()
        result = work()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
        if sum(walls) > budget_s:
            break
    return (statistics.median(walls), statistics.median(cpus), len(walls)), result


def tordyn(exe, args, repeat):
    out = subprocess.run([exe, "bench", *args, "--repeat", str(repeat)], check=True,
                         capture_output=True, text=True).stdout
    r = json.loads(out)
    return (r["median_s"], r["cpu_median_s"], r["repeat"]), r["result"]


def peer_modes(c, count):
    a = assembly(c)
    lam, _ = a.undamped_modal_analysis()
    w = np.sort(np.sqrt(np.abs(lam.real)))
    return w[:count] / (2 * np.pi)


def sensor_frf(c, name, q, omegas):
    kind, where = c["sensors"][name]
    if kind == "torque":
        left, right, k, damping = where
        return (k + 1j * omegas * damping) * (q[right] - q[left])
    if kind == "angle":
        return q[where]
    return 1j * omegas * q[where]


def peer_frf(c, input_station, sensor, f_hz):
    a = assembly(c)
    omegas = 2 * np.pi * np.asarray(f_hz)
    u = np.zeros((a.M.shape[0], len(omegas)), dtype=complex)
    u[c["node_of"][input_station], :] = 1.0
    q, _ = a.ss_response(u, omegas)
    return np.abs(sensor_frf(c, sensor, q, omegas))


def peer_transient(c, dt, duration):
    a = assembly(c)
    steps = int(round(duration / dt))
    times = np.arange(steps + 1) * dt
    e = ot.TransientExcitation(a.M.shape[0], times)
    for node, torque in c["loads"]:
        e.add_transient(node, np.full(len(times), torque))
    torques, speeds, _ = a.dsim(e)
    return torques, speeds


def check(what, ok, detail):
    print(f"  check {what}: {detail} -> {'ok' if ok else 'DISAGREE'}")
    if not ok:
        sys.exit(1)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tordyn", required=True, help="path of the release tordyn binary")
    p.add_argument("--dir", required=True, help="bench/peer (the model files)")
    p.add_argument("--repeat", type=int, default=7, help="timed runs per side (median)")
    p.add_argument("--budget", type=float, default=30.0,
                   help="stop repeating a peer workload once its runs took this long, s")
    a = p.parse_args()
    shaft, train = f"{a.dir}/shaft-400.toml", f"{a.dir}/train-11.toml"
    cs, ct = chain(shaft), chain(train)
    rows = []

    # 1. Lowest 10 modes of the 400-element shaft (rigid mode included).
    t_td, r = tordyn(a.tordyn, ["modes", shaft, "--count", "10"], a.repeat)
    t_ot, f_ot = timed(a.repeat, lambda: peer_modes(cs, 10), a.budget)
    f_td = np.array(r["frequency_hz"])
    # Reason: the same FE matrices; a dense eigensolver's relative error on these eigenvalues
    # is ~1e-13, the rigid mode comes out of it as rounding (< 0.01 Hz).
    rel = np.max(np.abs(f_td[1:] - f_ot[1:]) / f_td[1:])
    check("modes (400-element shaft)", rel < 1e-8 and abs(f_ot[0]) < 0.01 and f_td[0] == 0.0,
          f"max relative difference of the 9 elastic frequencies {rel:.1e} (tolerance 1e-8), "
          f"rigid mode {f_ot[0]:.1e} Hz")
    rows.append(("lowest 10 modes, 400-element shaft", t_td, t_ot))

    # 2. FRF 400 elements x 200 frequencies: angle of b per torque at a.
    f = [10.0 + 20.0 * i for i in range(200)]
    t_td, r = tordyn(a.tordyn, ["frf", shaft, "--f", "10:3990:20", "--input", "a",
                                "--sensor", "angle-b"], a.repeat)
    t_ot, h_ot = timed(a.repeat, lambda: peer_frf(cs, "a", "angle-b", f), a.budget)
    h_td = np.array(r["magnitude"])
    assert len(h_td) == 200 and np.allclose(r["frequency_hz"], f)
    # Reason: the same matrices solved two ways (O(n) series form, dense inverse); the dense
    # inverse loses ~cond * 1e-16 near the resonances (cond <= ~1e4 at zeta >= 0.025).
    rel = np.max(np.abs(h_td - h_ot) / h_ot)
    check("FRF |H| (400 elements x 200)", rel < 1e-6, f"max relative difference {rel:.1e} (tolerance 1e-6)")
    rows.append(("FRF, 400 elements x 200 frequencies", t_td, t_ot))

    # 3. FRF 11-DOF x 200: torque in c1 per torque at s10.
    f = [1.0 + 10.0 * i for i in range(200)]
    t_td, r = tordyn(a.tordyn, ["frf", train, "--f", "1:1991:10", "--input", "s10",
                                "--sensor", "torque-c1"], a.repeat)
    t_ot, h_ot = timed(a.repeat, lambda: peer_frf(ct, "s10", "torque-c1", f), a.budget)
    h_td = np.array(r["magnitude"])
    assert len(h_td) == 200 and np.allclose(r["frequency_hz"], f)
    rel = np.max(np.abs(h_td - h_ot) / h_ot)
    check("FRF |H| (11 DOF x 200)", rel < 1e-8, f"max relative difference {rel:.1e} (tolerance 1e-8)")
    rows.append(("FRF, 11 DOF x 200 frequencies", t_td, t_ot))

    # 4. Linear transient of the train: 1 N m at s10 from rest, 0.1 s at 10 us.
    dt, duration = 1e-5, 0.1
    t_td, r = tordyn(a.tordyn, ["transient", train, "--dt", str(dt), "--duration", str(duration)],
                     a.repeat)
    t_ot, (torques, speeds) = timed(a.repeat, lambda: peer_transient(ct, dt, duration),
                                   a.budget)
    n = len(r["time_s"])
    assert n == torques.shape[1], (n, torques.shape)
    # openTorsion's torque states are k (theta_l - theta_r) + c (speed_l - speed_r): minus tordyn's.
    t_c5 = -torques[ct["sensors"]["torque-c5"][1][0]]
    w_s10 = speeds[ct["node_of"]["s10"]]
    e_t = np.max(np.abs(np.array(r["sensors"]["torque-c5"]) - t_c5)) / np.max(np.abs(t_c5))
    e_w = np.max(np.abs(np.array(r["sensors"]["speed-s10"]) - w_s10)) / np.max(np.abs(w_s10))
    # Reason: trapezoidal rule (tordyn) against the exact zero-order-hold discretization
    # (openTorsion) of the same system under a constant torque: the trapezoidal rule's phase
    # error (omega h)^2 / 12 per radian, ~1e-5 over 0.1 s for the modes the step excites.
    check("transient (torque c5, speed s10)", max(e_t, e_w) < 1e-3,
          f"max difference / max value: torque {e_t:.1e}, speed {e_w:.1e} (tolerance 1e-3)")
    rows.append((f"linear transient, 11 DOF, {n - 1} steps", t_td, t_ot))

    print()
    print(f"median of {a.repeat} runs (peer: fewer past --budget {a.budget:.0f} s), seconds; "
          "tordyn timed in process by `tordyn bench`; CPU = all threads of the process")
    print(f"{'workload':<40} {'tordyn wall':>11} {'peer wall':>11} {'ratio':>7}   "
          f"{'tordyn CPU':>10} {'peer CPU':>10} {'ratio':>7}  runs")
    for name, (w1, c1, n1), (w2, c2, n2) in rows:
        print(f"{name:<40} {w1:>11.3e} {w2:>11.3e} {w2 / w1:>6.0f}x   "
              f"{c1:>10.3e} {c2:>10.3e} {c2 / c1:>6.0f}x  {n1}/{n2}")

if __name__ == "__main__":
    main()
