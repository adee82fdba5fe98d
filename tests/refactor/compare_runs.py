#!/usr/bin/env python3
"""Runs every shipped diagram with two ctrlgraph binaries and compares what they write.

    python3 tests/refactor/compare_runs.py --old OLD_BINARY --new NEW_BINARY [--out DIR]

Made for refactors that must not change behaviour: for each diagram in graphs/{standalone,arch1,arch2,arch12,
examples,bench} (and a 3-seed run, a no-world run and a failing run) both binaries run with the same arguments;
log.csv must be byte-identical, or, where it is not, identical value by value (the same f64 after parsing) with
only the changes made on purpose, each said in the report (numbers outside [1e-4, 1e16) now carry an exponent;
probes on a part's port are named as written), and summary.json must agree on every key except timing.
Exit 0 when everything agrees."""
import argparse, json, pathlib, re, subprocess, sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
TIMING = {"wall_s", "tick_us"}


def runs():
    for d in ["standalone", "arch1", "arch2", "arch12", "examples", "bench"]:
        for f in sorted((ROOT / "graphs" / d).glob("*.ron")):
            yield f"{d}/{f.stem}", [str(f.relative_to(ROOT))]
    yield "rlqr-3seeds", ["graphs/standalone/rlqr.ron", "--runs", "3", "--duration", "5"]
    yield "pid-gusts", ["graphs/standalone/pid.ron", "--scenario", "gusts"]
    yield "lqr-set", ["graphs/standalone/lqr.ron", "--set", "ctrl.q=[2,2,1,1,1,1,5,5]", "--duration", "5"]


def run(binary, args, out):
    p = subprocess.run([binary, "run", *args, "--out", str(out)], cwd=ROOT, capture_output=True, text=True)
    return p.returncode


def read_csv(p):
    lines = p.read_text().splitlines()
    return lines[0], [[float(v) for v in l.split(",")] for l in lines[1:]]


def renamed(header):
    """The old log named a probe on a part's port after the part's pass-through block (`dobc/port:d_hat.d_hat[0]`);
    it is now named as written (`dobc.d_hat[0]`): the one renaming made on purpose."""
    return re.sub(r"([^,]+?)/port:([A-Za-z_0-9]+)\.\2\[", r"\1.\2[", header)


def strip(summary):
    return {k: v for k, v in summary.items() if k not in TIMING}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--old", required=True)
    ap.add_argument("--new", required=True)
    ap.add_argument("--out", default="target/compare-runs")
    a = ap.parse_args()
    out = ROOT / a.out
    bad = 0
    for name, args in runs():
        o, n = out / "old" / name, out / "new" / name
        ro, rn = run(a.old, args, o), run(a.new, args, n)
        notes = []
        if ro != rn:
            notes.append(f"exit {ro} vs {rn}")
        logs = sorted(p.name for p in o.glob("log*.csv"))
        if logs != sorted(p.name for p in n.glob("log*.csv")):
            notes.append(f"log files differ: {logs} vs {sorted(p.name for p in n.glob('log*.csv'))}")
        for log in logs:
            if (o / log).read_bytes() == (n / log).read_bytes():
                continue
            ho, vo = read_csv(o / log)
            hn, vn = read_csv(n / log)
            if ho != hn and renamed(ho) != hn:
                notes.append(f"{log}: header differs:\n    {ho}\n    {hn}")
            elif vo != vn:
                notes.append(f"{log}: values differ")
            else:
                what = []
                if ho != hn:
                    what.append("probes on part ports named as written")
                if (o / log).read_text().splitlines()[1:] != (n / log).read_text().splitlines()[1:]:
                    what.append("number format (shortest round-trip with exponent)")
                print(f"  note {name}/{log}: same values; changed on purpose: {', '.join(what)}")
        so, sn = [strip(json.loads((d / "summary.json").read_text())) for d in (o, n)]
        if so != sn:
            keys = sorted(k for k in set(so) | set(sn) if so.get(k) != sn.get(k))
            notes.append(f"summary.json differs in {keys}")
        status = "same" if not notes else "DIFFERENT"
        bad += bool(notes)
        print(f"{status:9} {name}" + "".join(f"\n    {x}" for x in notes))
    print(f"{bad} of {len(list(runs()))} differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
