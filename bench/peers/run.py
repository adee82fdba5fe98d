#!/usr/bin/env python3
"""Speed comparison of ctrlgraph against Python peers on one closed loop (graphs/bench/lqr_euler.ron).

    python bench/peers/run.py [--ctrlgraph PATH] [--repeats R] [--out DIR]
                              [--only numpy,control,bdsim,collimator] [--no-ctrlgraph]

What it does, in order:

1. ``common.load_problem()`` parses the diagram and asserts its gain is scipy's DARE gain (1e-9) and its
   plant is the Euler S1 model, so every peer simulates the diagram's loop.
2. ctrlgraph: ``PATH run graphs/bench/lqr_euler.ron --duration 60 --out DIR/ctrlgraph`` gives the reference
   MAE (``summary.json`` -> ``metrics.mae_m``); ``PATH bench ... --ticks 6000 --repeats R --json`` gives its
   speed (``episode_us_per_tick.median``: a whole 6000-tick episode timed as one, / 6000).  The bench runs
   before and after the peers (same machine state, interleaved) and the better median is kept.
3. Each peer runs once and must agree with ctrlgraph's MAE to 1e-6 relative (with ``--no-ctrlgraph``: with
   the numpy loop's); a disagreement is reported with both numbers and the script exits 1.  Then the whole
   60 s simulation, model construction included, is timed R times (the slow peers max(2, R // 2) times) and
   the median wall time / 6000 is the peer's µs per tick.  pycollimator separates compile from run: its
   build + JIT compile + first run is reported separately and the compiled run is what is timed.
4. A markdown table (also DIR/peers.md) and DIR/peers.json with the numbers, versions and the machine.

Speed-up = peer µs/tick ÷ ctrlgraph episode µs/tick.  Targets: numpy ≥ 20×, python-control ≥ 300×, bdsim ≥ 300×, pycollimator ≥ 40× (set by the project).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import json
import os
import platform
import statistics
import subprocess
import sys
import time
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import common  # noqa: E402
from common import MAE_RTOL, N, REPO_ROOT, rel_diff  # noqa: E402

# Set from --diagram: graphs/bench/lqr_euler.ron (the quadrotor blocks) or lqr_generic.ron (generic blocks only).
DIAGRAM_REL = "graphs/bench/lqr_euler.ron"


@dataclass
class Row:
    peer: str
    key: str
    target: float | None  # minimum ctrlgraph speed-up
    mae: float | None = None
    peak: float | None = None
    max_nu: float | None = None
    agrees: bool | None = None
    rel_err: float | None = None
    us_per_tick: float | None = None
    repeats: int = 0
    samples_s: list[float] = field(default_factory=list)
    build_s: float | None = None  # compile/JIT time, where the library separates it from the run
    speedup: float | None = None
    met: bool | None = None
    note: str = ""


def _time(fn, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t0)
    return out


# ---------------------------------------------------------------------------------------------------------
# peers: key -> list of (row label, target speed-up, setup) where setup(problem, repeats) returns
# (first_result, timed_callable or already measured wall times, repeats, build_s)


def _peer_numpy(prob, r):
    m = importlib.import_module("numpy_loop")
    return m.simulate(prob), lambda: m.simulate(prob), r, None


def _peer_control(prob, r):
    m = importlib.import_module("python_control")
    return m.simulate(prob), lambda: m.simulate(prob), max(2, r // 2), None


def _peer_bdsim(prob, r):
    with contextlib.redirect_stdout(io.StringIO()):  # bdsim prints which toolboxes it did not find
        m = importlib.import_module("bdsim_peer")
    return m.simulate(prob), lambda: m.simulate(prob), max(2, r // 2), None


COLLIMATOR_PYTHON: str | None = None  # --collimator-python: run that peer in its own interpreter
_collimator_cache: dict = {}


def _collimator_subprocess(r: int) -> dict:
    """Both pycollimator modes measured once in the --collimator-python interpreter (cached)."""
    if not _collimator_cache:
        reps = {"in-model": r, "recorded": max(2, r // 2)}
        cmd = [COLLIMATOR_PYTHON, str(HERE / "collimator_peer.py"), "--json", str(reps["in-model"]), str(reps["recorded"])]
        p = subprocess.run(cmd, cwd=HERE, capture_output=True, text=True)
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{p.stderr[-3000:]}")
        _collimator_cache.update(json.loads(p.stdout.strip().splitlines()[-1]))
    return _collimator_cache


def _peer_collimator(mode):
    def setup(prob, r):
        if COLLIMATOR_PYTHON:
            res = _collimator_subprocess(r)["results"][mode]
            return tuple(res["first"]), res["samples_s"], len(res["samples_s"]), res["build_s"]
        m = importlib.import_module("collimator_peer")
        run, build_s, first = m.build_and_first_run(prob, mode)
        return first, run, (r if mode == "in-model" else max(2, r // 2)), build_s

    return setup


PEERS = {
    "numpy": [("numpy loop", 20.0, _peer_numpy)],
    "control": [("python-control", 300.0, _peer_control)],
    "bdsim": [("bdsim", 300.0, _peer_bdsim)],
    "collimator": [
        ("pycollimator (JAX, in-model metric)", 40.0, _peer_collimator("in-model")),
        ("pycollimator (JAX, recorded signals)", 40.0, _peer_collimator("recorded")),
    ],
}


# The continuous-plant loops (graphs/bench/lqr_cont.ron, RK4 1 ms; lqr_cont_dopri.ron, Dopri5): see
# continuous_peers.py. The numpy loop integrates as the diagram does (its RK4; for Dopri5 the exact zero-order-hold
# solution it converges to); bdsim runs in hybrid mode (continuous LTI_SS, clocked ZOH) on solve_ivp RK45 at
# rtol 1e-8, atol 1e-10; pycollimator (collimator_cont_peer.py) runs its own solver at rtol 1e-12, which it needs
# to agree to 1e-6. python-control has no peer of this loop here.


def _peer_numpy_cont(prob, r):
    m = importlib.import_module("continuous_peers")
    f = m.simulate_numpy_rk4 if prob.solver == "rk4" else m.simulate_numpy_exact
    return f(prob), lambda: f(prob), r, None


def _peer_bdsim_cont(prob, r):
    with contextlib.redirect_stdout(io.StringIO()):
        m = importlib.import_module("continuous_peers")
        importlib.import_module("bdsim")

    def run():
        return m.simulate_bdsim(prob, rtol=1e-8, atol=1e-10)

    return run(), run, max(2, r // 2), None


def _peer_collimator_cont(prob, r):
    """pycollimator (continuous LTISystem + ZeroOrderHold, rtol 1e-12): collimator_cont_peer.py."""
    if COLLIMATOR_PYTHON:
        cmd = [COLLIMATOR_PYTHON, str(HERE / "collimator_cont_peer.py"), "--json", str(REPO_ROOT / DIAGRAM_REL), str(r)]
        p = subprocess.run(cmd, cwd=HERE, capture_output=True, text=True)
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed:\n{p.stderr[-3000:]}")
        out = json.loads(p.stdout.strip().splitlines()[-1])
        _collimator_cache.setdefault("versions", out["versions"])
        res = out["results"]["in-model"]
        return tuple(res["first"]), res["samples_s"], len(res["samples_s"]), res["build_s"]
    m = importlib.import_module("collimator_cont_peer")
    res = m.measure(prob, r)
    return tuple(res["first"]), res["samples_s"], len(res["samples_s"]), res["build_s"]


PEERS_CONT = {
    "numpy": [("numpy loop (RK4 1 ms / exact ZOH)", 20.0, _peer_numpy_cont)],
    "bdsim": [("bdsim hybrid (LTI_SS + clocked ZOH, RK45 rtol 1e-8)", 100.0, _peer_bdsim_cont)],
    "collimator": [("pycollimator (JAX, LTISystem + ZeroOrderHold, rtol 1e-12, in-model metric)", None, _peer_collimator_cont)],
}


# ---------------------------------------------------------------------------------------------------------
# ctrlgraph


def ctrlgraph_mae(exe: Path, out: Path) -> dict:
    dest = out / "ctrlgraph"
    cmd = [str(exe), "run", DIAGRAM_REL, "--duration", "60", "--out", str(dest)]
    p = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"ctrlgraph run failed ({' '.join(cmd)}):\n{p.stdout}\n{p.stderr}")
    summary = json.loads((dest / "summary.json").read_text())
    m = summary["metrics"]
    if summary.get("ticks") != N:
        sys.exit(f"ctrlgraph ran {summary.get('ticks')} ticks, expected {N}")
    return {"mae": m["mae_m"], "peak": m.get("peak_m"), "max_nu": m.get("max_abs_cmd")}


def ctrlgraph_bench(exe: Path, repeats: int) -> dict:
    cmd = [str(exe), "bench", DIAGRAM_REL, "--ticks", str(N), "--repeats", str(repeats), "--json"]
    p = subprocess.run(cmd, cwd=REPO_ROOT, capture_output=True, text=True)
    if p.returncode != 0:
        sys.exit(f"ctrlgraph bench failed ({' '.join(cmd)}):\n{p.stdout}\n{p.stderr}")
    lines = [line for line in p.stdout.splitlines() if line.strip().startswith("{")]
    if not lines:
        sys.exit(f"ctrlgraph bench printed no JSON object:\n{p.stdout}")
    v = json.loads(lines[-1])
    for k in ("episode_us_per_tick", "tick_us"):
        if k not in v:
            sys.exit(f"ctrlgraph bench JSON lacks `{k}`: {v}")
    return v


# ---------------------------------------------------------------------------------------------------------
# environment


def _version(mod: str) -> str:
    try:
        from importlib.metadata import version

        return version(mod)
    except Exception:  # noqa: BLE001
        return "not installed"


def environment() -> dict:
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        nproc = int(subprocess.run(["nproc"], capture_output=True, text=True).stdout.strip())
    except (OSError, ValueError):
        nproc = os.cpu_count()
    return {
        "python": platform.python_version(),
        "numpy": _version("numpy"),
        "scipy": _version("scipy"),
        "control": _version("control"),
        "bdsim": _version("bdsim"),
        "pycollimator": _version("pycollimator"),
        "jax": _version("jax"),
        "jaxlib": _version("jaxlib"),
        "nproc": nproc,
        "cpu": cpu,
        "platform": platform.platform(),
    }


# ---------------------------------------------------------------------------------------------------------
# report


def _f(v, fmt):
    return "–" if v is None else format(v, fmt)


def markdown(rows: list[Row], cg: dict | None, env: dict, ref_label: str) -> str:
    out = [f"# ctrlgraph vs Python peers: `{DIAGRAM_REL}`, 6000 ticks (60 s at 100 Hz)", ""]
    out.append(f"MAE agreement: |MAE_peer − MAE_ref| ≤ {MAE_RTOL:g}·MAE_ref, reference = {ref_label}.")
    out.append("µs/tick = median wall time of the whole 60 s simulation (model construction included unless")
    out.append("a compile time is shown separately) ÷ 6000.  Speed-up = peer µs/tick ÷ ctrlgraph episode µs/tick.")
    out.append("")
    out.append("| peer | MAE (m) | agrees | µs/tick | ctrlgraph speed-up | target | met? |")
    out.append("|---|---|---|---|---|---|---|")
    if cg is not None:
        out.append(
            f"| ctrlgraph (`bench`, episode) | {cg['mae']:.12g} | reference | "
            f"{cg['episode_us']:.3f} | 1× | – | – |"
        )
    for r in rows:
        agrees = "–" if r.agrees is None else ("yes" if r.agrees else f"**NO** ({r.rel_err:.1e})")
        if r.agrees and r.rel_err is not None:
            agrees = f"yes ({r.rel_err:.0e})"
        sp = "–" if r.speedup is None else f"{r.speedup:,.0f}×" if r.speedup >= 10 else f"{r.speedup:.2f}×"
        met = "–" if r.met is None else ("yes" if r.met else "**no**")
        label = r.peer + (f" [{r.note}]" if r.note and r.mae is None else "")
        out.append(
            f"| {label} | {_f(r.mae, '.12g')} | {agrees} | {_f(r.us_per_tick, '.3f')} | {sp} | "
            f"{'–' if r.target is None else f'≥ {r.target:g}×'} | {met} |"
        )
    out.append("")
    notes = [r for r in rows if r.build_s is not None or r.note]
    for r in notes:
        bits = []
        if r.build_s is not None:
            bits.append(f"build + JIT compile + first run {r.build_s:.2f} s (not in µs/tick)")
        if r.repeats:
            bits.append(f"{r.repeats} timed repeats")
        if r.note:
            bits.append(r.note)
        out.append(f"- {r.peer}: " + "; ".join(bits))
    for r in rows:
        if r.build_s is None and not r.note and r.repeats:
            out.append(f"- {r.peer}: {r.repeats} timed repeats")
    if cg is not None:
        out.append(
            f"- ctrlgraph: `bench --ticks {N} --repeats {cg['repeats']}` before and after the peers, better median "
            f"kept: episode median {cg['episode_us']:.3f} µs/tick (runs: "
            + ", ".join(f"{b['episode_us_per_tick']['median']:.3f}" for b in cg["bench"])
            + f"); per-tick clock median {cg['tick_us_median']:.3f} µs, p99 {cg['tick_us_p99']:.3f} µs"
        )
    out.append("")
    out.append(
        "Environment: python {python}, numpy {numpy}, scipy {scipy}, control {control}, bdsim {bdsim}, "
        "pycollimator {pycollimator} (jax {jax}, jaxlib {jaxlib}, CPU, x64); nproc {nproc}; CPU {cpu}.".format(**env)
    )
    if "collimator_env" in env:
        c = env["collimator_env"]
        out.append(f"pycollimator ran in its own environment ({c['python']}: numpy {c['numpy']}, scipy {c['scipy']}).")
    return "\n".join(out) + "\n"


def set_diagram(rel: str) -> None:
    global DIAGRAM_REL
    DIAGRAM_REL = rel


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--ctrlgraph", default="target/release/ctrlgraph", help="ctrlgraph binary (relative to repo root)")
    ap.add_argument(
        "--diagram",
        default="graphs/bench/lqr_euler.ron",
        help="ctrlgraph's diagram of the loop (relative to repo root): graphs/bench/lqr_euler.ron, "
        "graphs/bench/lqr_generic.ron (the same loop from generic blocks), or the continuous-plant loops "
        "graphs/bench/lqr_cont.ron (RK4) and lqr_cont_dopri.ron (Dopri5), whose peers are numpy and bdsim's hybrid mode",
    )
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats (slow peers: max(2, R // 2))")
    ap.add_argument("--out", default="runs/peers", help="output folder (relative to repo root)")
    ap.add_argument("--only", default="numpy,control,bdsim,collimator", help="comma-separated peers")
    ap.add_argument("--no-ctrlgraph", action="store_true", help="skip ctrlgraph; check peers against numpy")
    ap.add_argument(
        "--collimator-python",
        help="python of a separate environment with requirements-collimator.txt (pycollimator needs numpy ~= 1.26, "
        "bdsim numpy >= 2); the collimator peer then runs there",
    )
    ap.add_argument(
        "--check",
        action="store_true",
        help="agreement only (CI): run ctrlgraph and each peer once, compare MAEs, time nothing; a peer that is "
        "not installed is a failure",
    )
    a = ap.parse_args()
    set_diagram(a.diagram)

    import continuous_peers

    continuous = continuous_peers.is_continuous(REPO_ROOT / DIAGRAM_REL)
    peers = PEERS_CONT if continuous else PEERS
    only = [s.strip() for s in a.only.split(",") if s.strip()]
    if continuous:
        skipped = [s for s in only if s in PEERS and s not in PEERS_CONT]
        if skipped:
            print(f"{DIAGRAM_REL} has a continuous plant: no {', '.join(skipped)} peer for it, left out")
        only = [s for s in only if s not in skipped]
    unknown = [s for s in only if s not in peers]
    if unknown:
        ap.error(f"unknown peer(s) {unknown}; choose from {list(PEERS)}")
    out = (REPO_ROOT / a.out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    r = max(1, a.repeats)

    global COLLIMATOR_PYTHON
    COLLIMATOR_PYTHON = a.collimator_python
    if continuous:
        prob = continuous_peers.load_problem(REPO_ROOT / DIAGRAM_REL)
        print(f"diagram {DIAGRAM_REL}: K = scipy DARE gain (≤ 1e-9), A/B = continuous S1 model, {prob.solver}: ok")
    else:
        prob = common.load_problem(REPO_ROOT / DIAGRAM_REL)
        print(f"diagram {DIAGRAM_REL}: K = scipy DARE gain (≤ 1e-9), Ad/Bd = Euler S1 model: ok")

    cg = None
    if not a.no_ctrlgraph:
        exe = Path(a.ctrlgraph)
        exe = exe if exe.is_absolute() else REPO_ROOT / exe
        if not exe.exists():
            sys.exit(f"ctrlgraph binary {exe} not found (cargo build --release, or pass --no-ctrlgraph)")
        ref = ctrlgraph_mae(exe, out)
        if a.check:
            cg = None
            print(f"ctrlgraph: MAE {ref['mae']:.12g} m")
        else:
            cg = {**ref, "exe": str(exe), "repeats": r, "bench": [ctrlgraph_bench(exe, r)]}
            b = cg["bench"][0]
            print(f"ctrlgraph: MAE {ref['mae']:.12g} m; bench episode {b['episode_us_per_tick']['median']:.3f} µs/tick")
        ref_mae, ref_label = ref["mae"], "ctrlgraph `run` summary.json"
    else:
        import numpy_loop

        ref_mae = (peers["numpy"][0][2](prob, 1)[0][0]) if continuous else numpy_loop.simulate(prob)[0]
        ref_label = "the numpy loop (--no-ctrlgraph)"
        print(f"no ctrlgraph: reference MAE {ref_mae:.12g} m from the numpy loop")

    rows: list[Row] = []
    failed = False
    for key in only:
        for label, target, setup in peers[key]:
            row = Row(peer=label, key=key, target=target)
            rows.append(row)
            print(f"{label}: ", end="", flush=True)
            try:
                first, fn, reps, build_s = setup(prob, r)
            except ImportError as e:
                row.note = f"not installed: {e}"
                print(row.note)
                failed |= a.check
                continue
            except Exception as e:  # noqa: BLE001
                row.note = f"failed: {type(e).__name__}: {e}"
                print(row.note)
                traceback.print_exc()
                failed = True
                continue
            row.mae, row.peak, row.max_nu = (float(v) for v in first)
            row.build_s = build_s
            row.rel_err = rel_diff(row.mae, ref_mae)
            row.agrees = bool(row.rel_err <= MAE_RTOL)
            if not row.agrees:
                failed = True
                print(
                    f"\n  DISAGREES: MAE {row.mae:.15g} vs {ref_label} {ref_mae:.15g} "
                    f"(relative {row.rel_err:.3e} > {MAE_RTOL:g}); not timed"
                )
                continue
            if a.check:
                print(f"MAE {row.mae:.15g}, agrees (relative difference {row.rel_err:.1e} ≤ {MAE_RTOL:g})")
                continue
            print(f"MAE {row.mae:.12g} (rel {row.rel_err:.1e}); timing {reps} repeats ... ", end="", flush=True)
            row.repeats = reps
            row.samples_s = list(fn) if isinstance(fn, list) else _time(fn, reps)
            row.us_per_tick = statistics.median(row.samples_s) / N * 1e6
            print(f"{row.us_per_tick:.3f} µs/tick" + (f" (build+JIT {build_s:.2f} s)" if build_s else ""))

    if cg is not None:
        cg["bench"].append(ctrlgraph_bench(Path(cg["exe"]), r))
        best = min(cg["bench"], key=lambda b: b["episode_us_per_tick"]["median"])
        cg["episode_us"] = best["episode_us_per_tick"]["median"]
        cg["episode_us_min"] = min(b["episode_us_per_tick"]["min"] for b in cg["bench"])
        cg["tick_us_median"] = best["tick_us"]["median"]
        cg["tick_us_p99"] = best["tick_us"]["p99"]
        for row in rows:
            if row.us_per_tick is not None:
                row.speedup = row.us_per_tick / cg["episode_us"]
                row.met = bool(row.target is None or row.speedup >= row.target)

    if a.check:
        print("peer check: " + ("FAILED" if failed else f"every peer agrees with {ref_label} to {MAE_RTOL:g}"))
        return 1 if failed else 0

    env = environment()
    if _collimator_cache:
        env["collimator_env"] = {"python": COLLIMATOR_PYTHON, **_collimator_cache["versions"]}
        env["pycollimator"] = _collimator_cache["versions"]["pycollimator"]
        env["jax"] = _collimator_cache["versions"]["jax"]
        env["jaxlib"] = _collimator_cache["versions"]["jaxlib"]
    md = markdown(rows, cg, env, ref_label)
    print()
    print(md)
    (out / "peers.md").write_text(md)
    payload = {
        "diagram": DIAGRAM_REL,
        "ticks": N,
        "period_s": common.T,
        "mae_rtol": MAE_RTOL,
        "reference": ref_label,
        "reference_mae": ref_mae,
        "ctrlgraph": cg,
        "peers": [asdict(x) for x in rows],
        "environment": env,
    }
    (out / "peers.json").write_text(json.dumps(payload, indent=2) + "\n")
    print(f"wrote {out / 'peers.md'} and {out / 'peers.json'}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
