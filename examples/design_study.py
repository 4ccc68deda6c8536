"""Design study of the MR dampers on a distributed engine (issue 15 item 3).

A Monte Carlo over drive trains built from one model file: each sample draws the ring
inertia of every damper, the station every damper sits at, and the manufacturing tolerance of
every coupling stiffness and of the shaft material's shear modulus; for each train it finds
the open-loop optimum of eq. (5.1) (`Model.optimize`: the common damper coefficient that
minimizes the worst case of |FRF| over the band) and the worst-case reduction against the
passive train (d at 0 A).

The samples run on Dask distributed: a LocalCluster on this machine by default (nothing else
to install), or a running cluster with `--scheduler tcp://HOST:8786` (every worker needs
`pip install ./crates/tordyn-py` and numpy). Sample i draws its numbers from a generator
seeded with (seed, i) alone, and the merged rows are sorted by index, so the output files are
the same byte for byte for any number of workers or partitions.

    python examples/design_study.py --out study-mc                # 10^4 trains, local
    python examples/design_study.py --samples 200 --workers 4 --out quick
    python examples/design_study.py --scheduler tcp://10.0.0.5:8786 --out big

Writes into --out: samples.csv (one row per train), summary.json, and three SVG figures:
reduction_vs_ring_inertia.svg, reduction_vs_position.svg, reduction_spread.svg.
Cost: ~0.06 s per train on one core (the hybrid model's optimum: 70 worst cases over 1501
scan frequencies, each scan point from the ring-free port block solved once per frequency,
then the passive train and the two checks of `Model.optimize`): the default 10^4 trains took
156 s on two workers of two idle cores (2000 took 164 s on a busy machine; ~0.5 s per train
before the port blocks: ~45 min).
"""

import argparse
import json
import math
import pathlib
import re
import sys

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]

# Ring inertia range of each damper (log-uniform): this factor below and above its own.
RING_INERTIA_FACTOR = 2.0
# Relative standard deviations of the manufacturing tolerances.
COUPLING_STIFFNESS_SIGMA = 0.05
SHEAR_MODULUS_SIGMA = 0.02


def draw(seed, index, couplings, lay):
    """The parameters of sample `index`: a function of (seed, index) and the model only."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, index]))
    ring = {}
    for d, v in lay.items():
        lo, hi = (math.log(x) for x in v["ring_inertia_kg_m2"])
        ring[d] = float(math.exp(rng.uniform(lo, hi)))
    return {
        "ring_inertia_kg_m2": ring,
        "station": {d: str(rng.choice(v["stations"])) for d, v in lay.items()},
        "stiffness_factor": {
            c: float(1.0 + COUPLING_STIFFNESS_SIGMA * rng.standard_normal()) for c in couplings
        },
        "shear_modulus_factor": float(1.0 + SHEAR_MODULUS_SIGMA * rng.standard_normal()),
    }


def blocks(text):
    """(header, lines) of each TOML table in order; the part before the first header has ''."""
    out = [["", []]]
    for line in text.splitlines(keepends=True):
        if re.match(r"\s*\[", line):
            out.append([line.strip(), []])
        out[-1][1].append(line)
    return out


def name_of(lines):
    for line in lines:
        m = re.match(r'\s*name\s*=\s*"([^"]*)"', line)
        if m:
            return m.group(1)
    return None


def set_key(lines, key, value):
    """Replace `key = ...` in a table's lines by `key = value` (value already TOML)."""
    pattern = re.compile(rf"^(\s*{re.escape(key)}\s*=\s*)([^#\n]*)(.*)$", re.S)
    for k, line in enumerate(lines):
        m = pattern.match(line)
        if m:
            lines[k] = f"{m.group(1)}{value}{m.group(3) or chr(10)}"
            return
    raise ValueError(f"no `{key}` in table {name_of(lines)!r}")


def scale_key(lines, key, factor):
    pattern = re.compile(rf"^\s*{re.escape(key)}\s*=\s*([-+0-9.eE_]+)")
    for line in lines:
        m = pattern.match(line)
        if m:
            set_key(lines, key, repr(float(m.group(1).replace("_", "")) * factor))
            return


def variant(base, p):
    """The model text of the train with parameters `p`."""
    out = []
    for header, lines in blocks(base):
        lines = list(lines)
        name = name_of(lines)
        if header == "[[damper]]" and name in p["station"]:
            set_key(lines, "station", f'"{p["station"][name]}"')
            set_key(lines, "ring_inertia_kg_m2", repr(p["ring_inertia_kg_m2"][name]))
        elif header == "[[coupling]]" and name in p["stiffness_factor"]:
            scale_key(lines, "stiffness_nm_per_rad", p["stiffness_factor"][name])
        elif header == "[[material]]":
            scale_key(lines, "shear_modulus_pa", p["shear_modulus_factor"])
        out.extend(lines)
    return "".join(out)


def value_of(lines, key):
    for line in lines:
        m = re.match(rf'\s*{re.escape(key)}\s*=\s*("?)([^"#\n]*)\1', line)
        if m:
            return m.group(2).strip()
    return None


def layout(base):
    """What the study varies, taken from the model: per damper, the stations it may sit at
    (its own and its neighbours in the file's station order, the chain order of the examples)
    and its ring-inertia range (RING_INERTIA_FACTOR below and above its own)."""
    stations = [name_of(lines) for header, lines in blocks(base) if header == "[[station]]"]
    out = {}
    for header, lines in blocks(base):
        if header != "[[damper]]":
            continue
        name, station = name_of(lines), value_of(lines, "station")
        ring = float(value_of(lines, "ring_inertia_kg_m2").replace("_", ""))
        k = stations.index(station)
        out[name] = {
            "stations": stations[max(k - 1, 0):k + 2],
            "ring_inertia_kg_m2": (ring / RING_INERTIA_FACTOR, ring * RING_INERTIA_FACTOR),
        }
    return out


def couplings_of(base):
    return [name_of(lines) for header, lines in blocks(base) if header == "[[coupling]]"]


def run_partition(base, seed, indices, band_hz):
    """Rows of the samples `indices` (runs on a worker)."""
    import tordyn

    couplings = couplings_of(base)
    lay = layout(base)
    rows = []
    for i in indices:
        p = draw(seed, i, couplings, lay)
        row = {"index": i, **flat(p)}
        try:
            model = tordyn.Model.from_toml(variant(base, p), file=f"sample-{i}.toml")
            r = model.optimize(band_hz=band_hz)
            row.update(
                status="ok",
                d0_nms_per_rad=float(r["optimal_damping_nms_per_rad"][0]),
                current_a=float(r["current_a"][0]),
                min_max_frf=r["min_max_frf"],
                peak_frequency_hz=r["peak_frequency_hz"],
                passive_max_frf=r["passive_max_frf"],
                # No improvement over the passive train beyond the optimizer's tolerance.
                reduction=1.0 if r["reduction"] is None else r["reduction"],
            )
        except tordyn.TordynError as e:
            row.update({k: math.nan for k in RESULTS}, status=f"failed: {e}")
        rows.append(row)
    return rows


RESULTS = ["d0_nms_per_rad", "current_a", "min_max_frf", "peak_frequency_hz",
           "passive_max_frf", "reduction"]


def flat(p):
    row = {}
    for d in p["station"]:
        row[f"ring_inertia_{d}_kg_m2"] = p["ring_inertia_kg_m2"][d]
        row[f"station_{d}"] = p["station"][d]
    for c, f in p["stiffness_factor"].items():
        row[f"stiffness_factor_{c}"] = f
    row["shear_modulus_factor"] = p["shear_modulus_factor"]
    return row


def cell(v):
    """Shortest round-trip text of a value (the same bytes on every machine)."""
    if isinstance(v, float):
        return repr(v)
    text = str(v)
    return '"' + text.replace('"', '""') + '"' if ("," in text or '"' in text) else text


def write_csv(path, rows):
    columns = list(rows[0])
    lines = [",".join(columns)] + [",".join(cell(r[c]) for c in columns) for r in rows]
    path.write_text("\n".join(lines) + "\n")


def quantiles(values):
    v = np.sort(np.asarray(values, dtype=float))
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return None
    return {q: float(np.quantile(v, p)) for q, p in
            [("min", 0.0), ("p10", 0.1), ("median", 0.5), ("p90", 0.9), ("max", 1.0)]}


def summary(rows, args, lay):
    ok = [r for r in rows if r["status"] == "ok"]
    by_position = {}
    for r in ok:
        key = " + ".join(r[f"station_{d}"] for d in lay)
        by_position.setdefault(key, []).append(r["reduction"])
    return {
        "written_by": "examples/design_study.py",
        "model": str(args.model_name),
        "samples": len(rows),
        "failed": len(rows) - len(ok),
        "seed": args.seed,
        "band_hz": None if args.band is None else list(args.band),
        "varied": {d: {"stations": v["stations"], "ring_inertia_kg_m2": list(v["ring_inertia_kg_m2"])}
                   for d, v in lay.items()},
        "reduction": quantiles([r["reduction"] for r in ok]),
        "d0_nms_per_rad": quantiles([r["d0_nms_per_rad"] for r in ok]),
        "reduction_by_position": {k: quantiles(v) for k, v in sorted(by_position.items())},
    }


# ---- figures: plain SVG, so that nothing beyond numpy is needed ----------------------------

W, H, L, R, T, B = 720, 440, 70, 20, 40, 70


def svg_frame(title, xlabel, ylabel, xs, ys, xticks, yticks, body):
    def sx(x):
        return L + (x - xs[0]) / (xs[1] - xs[0]) * (W - L - R)

    def sy(y):
        return H - B - (y - ys[0]) / (ys[1] - ys[0]) * (H - T - B)

    out = [f'<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" '
           f'font-family="sans-serif" font-size="12">',
           f'<rect width="{W}" height="{H}" fill="white"/>',
           f'<text x="{W / 2}" y="22" text-anchor="middle" font-size="14">{title}</text>',
           f'<rect x="{L}" y="{T}" width="{W - L - R}" height="{H - T - B}" fill="none" stroke="black"/>']
    for x, label in xticks:
        # A label of several lines (`a\nb`) as stacked lines.
        lines = "".join(f'<tspan x="{sx(x):.1f}" dy="{0 if k == 0 else 13}">{part}</tspan>'
                        for k, part in enumerate(str(label).split("\n")))
        out.append(f'<line x1="{sx(x):.1f}" y1="{H - B}" x2="{sx(x):.1f}" y2="{H - B + 5}" stroke="black"/>'
                   f'<text x="{sx(x):.1f}" y="{H - B + 18}" text-anchor="middle">{lines}</text>')
    for y in yticks:
        out.append(f'<line x1="{L - 5}" y1="{sy(y):.1f}" x2="{L}" y2="{sy(y):.1f}" stroke="black"/>'
                   f'<text x="{L - 8}" y="{sy(y) + 4:.1f}" text-anchor="end">{y:g}</text>')
    out.append(f'<text x="{W / 2}" y="{H - 15}" text-anchor="middle">{xlabel}</text>')
    out.append(f'<text transform="translate(18,{H / 2}) rotate(-90)" text-anchor="middle">{ylabel}</text>')
    out.extend(body(sx, sy))
    out.append("</svg>\n")
    return "\n".join(out)


def nice_ticks(lo, hi, n=6):
    step = 10 ** math.floor(math.log10((hi - lo) / n))
    for m in (1, 2, 5, 10):
        if (hi - lo) / (m * step) <= n:
            step *= m
            break
    first = math.ceil(lo / step) * step
    return [round(first + k * step, 12) for k in range(int((hi - first) / step) + 1)]


def y_range(values):
    lo, hi = float(np.min(values)), float(np.max(values))
    pad = 0.05 * (hi - lo or 1.0)
    return lo - pad, hi + pad


def figures(out, rows, lay):
    ok = [r for r in rows if r["status"] == "ok"]
    if not ok:
        return
    red = np.array([r["reduction"] for r in ok])
    ys = y_range(red)
    yt = nice_ticks(*ys)
    # Reduction against the rings' mean inertia (log axis).
    inertia = np.array([np.mean([r[f"ring_inertia_{d}_kg_m2"] for d in lay]) for r in ok])
    lo = min(v["ring_inertia_kg_m2"][0] for v in lay.values())
    hi = max(v["ring_inertia_kg_m2"][1] for v in lay.values())
    xs = (math.log10(lo), math.log10(hi))
    xt = [(math.log10(v), f"{v:.3g}") for v in np.geomspace(lo, hi, 5)]
    dots = lambda sx, sy: [f'<circle cx="{sx(math.log10(x)):.1f}" cy="{sy(y):.1f}" r="1.6" '
                           f'fill="#1f77b4" fill-opacity="0.5"/>' for x, y in zip(inertia, red)]
    (out / "reduction_vs_ring_inertia.svg").write_text(svg_frame(
        "Worst-case reduction at the open-loop optimum against ring inertia",
        "mean ring inertia of the dampers [kg m^2]", "reduction (passive / optimum) [-]",
        xs, ys, xt, yt, dots))
    # Reduction per damper placement: median and 10-90 % range.
    groups = {}
    for r in ok:
        groups.setdefault(" + ".join(r[f"station_{d}"] for d in lay), []).append(r["reduction"])
    keys = sorted(groups)
    xt = [(k + 0.5, name) for k, name in enumerate(keys)]

    def bars(sx, sy):
        body = []
        for k, name in enumerate(keys):
            q = quantiles(groups[name])
            x = sx(k + 0.5)
            body.append(f'<line x1="{x:.1f}" y1="{sy(q["p10"]):.1f}" x2="{x:.1f}" y2="{sy(q["p90"]):.1f}" '
                        f'stroke="#1f77b4" stroke-width="6"/>'
                        f'<circle cx="{x:.1f}" cy="{sy(q["median"]):.1f}" r="4" fill="#d62728"/>')
        return body

    xt = [(x, name.replace(" + ", "\n")) for x, name in xt]
    (out / "reduction_vs_position.svg").write_text(svg_frame(
        "Worst-case reduction by damper placement (median, 10-90 %)",
        "stations of " + ", ".join(lay) + " (top to bottom)", "reduction [-]",
        (0, len(keys)), ys, xt, yt, bars))
    # Spread over the tolerances: histogram of the reduction.
    counts, edges = np.histogram(red, bins=40, range=ys)
    top = max(1, int(counts.max()))
    hist = lambda sx, sy: [
        f'<rect x="{sx(a):.1f}" y="{sy(c):.1f}" width="{max(sx(b) - sx(a) - 1, 0.5):.1f}" '
        f'height="{sy(0) - sy(c):.1f}" fill="#2ca02c"/>' for a, b, c in zip(edges[:-1], edges[1:], counts)]
    (out / "reduction_spread.svg").write_text(svg_frame(
        "Spread of the worst-case reduction over inertias, placements and tolerances",
        "reduction (passive / optimum) [-]", "trains", ys, (0, top * 1.05),
        [(t, f"{t:g}") for t in yt], nice_ticks(0, top * 1.05), hist))


OUTPUTS = ["samples.csv", "summary.json", "reduction_vs_ring_inertia.svg",
           "reduction_vs_position.svg", "reduction_spread.svg"]


def refuse_foreign_output(out, ap):
    """Replace the study's files only where an earlier run of this script wrote them."""
    if out.exists() and not out.is_dir():
        ap.error(f"--out {out} exists and is not a directory")
    present = [n for n in OUTPUTS if (out / n).exists()]
    if not present:
        return
    try:
        ours = json.loads((out / "summary.json").read_text()).get("written_by") == "examples/design_study.py"
    except (OSError, ValueError, AttributeError):
        ours = False
    if not ours:
        ap.error(f"--out {out} holds {', '.join(present)} not written by this study: "
                 "move them or choose another --out")


def parse_band(text):
    a, b = (float(v) for v in text.split(":"))
    return a, b


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--model", default=str(ROOT / "examples" / "lab-rig.toml"), help="model file")
    ap.add_argument("--samples", type=int, default=10_000, help="trains (default 10^4)")
    ap.add_argument("--seed", type=int, default=2024, help="seed of the whole study")
    ap.add_argument("--band", type=parse_band, default=None,
                    help="worst-case band A:B, Hz (default: the model's band, from its modes)")
    ap.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    ap.add_argument("--partitions", type=int, default=None,
                    help="tasks the samples are cut into (default 8 per worker)")
    ap.add_argument("--scheduler", default=None,
                    help="address of a running Dask scheduler (tcp://HOST:8786) instead of a LocalCluster")
    ap.add_argument("--out", required=True, help="output directory")
    args = ap.parse_args(argv)
    if args.samples < 1 or args.workers < 1:
        ap.error("--samples and --workers must be at least 1")
    base = pathlib.Path(args.model).read_text()
    import tordyn

    args.model_name = tordyn.Model.from_toml(base, file=args.model).name  # refuse a bad file early
    lay = layout(base)
    if not lay:
        ap.error(f"--model {args.model} has no [[damper]]: there is nothing to place or size")
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        ap.error("the design study runs its samples on Dask: install it with "
                 "`pip install \"dask[distributed]\"` (python/requirements-test.txt has the "
                 "tested versions)")
    out = pathlib.Path(args.out)
    refuse_foreign_output(out, ap)
    out.mkdir(parents=True, exist_ok=True)

    if args.scheduler:
        client, cluster = Client(args.scheduler), None
    else:
        cluster = LocalCluster(n_workers=args.workers, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        workers = max(1, len(client.scheduler_info()["workers"]))
        parts = args.partitions or 8 * workers
        chunks = [list(c) for c in np.array_split(np.arange(args.samples), parts) if len(c)]
        futures = client.map(run_partition, [base] * len(chunks), [args.seed] * len(chunks),
                             [[int(i) for i in c] for c in chunks], [args.band] * len(chunks),
                             pure=False)
        rows = sorted((r for part in client.gather(futures) for r in part), key=lambda r: r["index"])
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    write_csv(out / "samples.csv", rows)
    s = summary(rows, args, lay)
    (out / "summary.json").write_text(json.dumps(s, indent=2, sort_keys=True) + "\n")
    figures(out, rows, lay)
    print(f"{len(rows)} trains ({s['failed']} failed) on {workers} workers, {len(chunks)} partitions; "
          f"median reduction {s['reduction']['median']:.3f}; wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
