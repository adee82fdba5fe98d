#!/usr/bin/env python3
"""Checks the Kubernetes Indexed Job of docs/scaling.md without a cluster.

    python3 -m venv target/k8s-venv && target/k8s-venv/bin/pip install kubernetes-validate==1.37.0
    target/k8s-venv/bin/python tests/slurm/check_k8s.py [--ctrlgraph target/debug/ctrlgraph]

1. The manifest (the first ```yaml block after "### Kubernetes Indexed Job") validates, strictly (no unknown
   field), against the Kubernetes OpenAPI schemas that kubernetes-validate bundles, for 1.25 and 1.37.
2. What the schema does not say: completionMode is Indexed, completions equals the N of `--shard
   "${JOB_COMPLETION_INDEX}/N"`, restartPolicy is Never, the output folder is on the mounted volume.
3. With --ctrlgraph: the container's command runs under /bin/sh once per index 0..N-1 with JOB_COMPLETION_INDEX
   set, as the pods would (the image's /app is this checkout, ./target/release/ctrlgraph the given binary,
   /results a temporary folder), and `ctrlgraph merge` of the N folders must equal the unsharded sweep byte for
   byte. No container, scheduler or volume is involved: that part is not tested here.
"""
import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

import kubernetes_validate
import yaml

ROOT = Path(__file__).resolve().parents[2]
DOC = ROOT / "docs/scaling.md"


def fail(msg):
    sys.exit(f"FAIL: {msg}")


def manifest_text():
    lines = DOC.read_text().splitlines()
    try:
        start = lines.index("### Kubernetes Indexed Job")
    except ValueError:
        fail(f"{DOC}: no '### Kubernetes Indexed Job' section")
    block, inside = [], False
    for line in lines[start:]:
        if not inside and line.startswith("```yaml"):
            inside = True
        elif inside and line.startswith("```"):
            return "\n".join(block) + "\n"
        elif inside:
            block.append(line)
    fail(f"{DOC}: no ```yaml block in the Kubernetes section")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--ctrlgraph", help="run the pods' command with this binary and merge")
    a = ap.parse_args()
    job = yaml.safe_load(manifest_text())
    for version in ["1.25.0", "1.37.0"]:
        try:
            kubernetes_validate.validate(job, version, strict=True)
        except kubernetes_validate.ValidationError as e:
            where = ".".join(str(x) for x in getattr(e, "path", [])) or "the top level"
            fail(f"the manifest in {DOC} does not validate against Kubernetes {version}, at {where}: "
                 f"{getattr(e, 'message', e)}")
        print(f"ok: the Job validates strictly against the Kubernetes {version} schema (kubernetes-validate)")

    spec = job["spec"]
    pod = spec["template"]["spec"]
    (container,) = pod["containers"]
    if spec.get("completionMode") != "Indexed":
        fail(f"completionMode is {spec.get('completionMode')!r}, not Indexed: no JOB_COMPLETION_INDEX")
    if pod.get("restartPolicy") != "Never":
        fail("restartPolicy must be Never (a failed pod is retried as a new pod, up to backoffLimit)")
    (script,) = container["args"]
    m = re.search(r'--shard "\$\{JOB_COMPLETION_INDEX\}/(\d+)"', script)
    if not m:
        fail(f"the command does not shard by JOB_COMPLETION_INDEX: {script}")
    n = int(m.group(1))
    if spec["completions"] != n:
        fail(f"completions {spec['completions']} but the command splits into --shard K/{n}")
    mounts = [v["mountPath"] for v in container.get("volumeMounts", [])]
    out = re.search(r'--out "([^"$]*)/shard-\$\{JOB_COMPLETION_INDEX\}"', script)
    if not out or out.group(1) not in mounts:
        fail(f"the shards are not written below a mounted volume ({mounts}): {script}")
    print(f"ok: Indexed, {n} completions = --shard K/{n}, restartPolicy Never, output on {out.group(1)}")

    if not a.ctrlgraph:
        return
    bin_ = Path(a.ctrlgraph).resolve()
    sweep = re.search(r"sweep (\S+\.ron)", script).group(1)
    with tempfile.TemporaryDirectory(prefix="ctrlgraph-k8s.") as tmp:
        results = Path(tmp, "results")
        results.mkdir()
        local = script.replace("./target/release/ctrlgraph", str(bin_)).replace(out.group(1) + "/", f"{results}/")
        for k in range(n):
            env = dict(os.environ, JOB_COMPLETION_INDEX=str(k))
            r = subprocess.run(container["command"] + [local], cwd=ROOT, env=env, capture_output=True, text=True)
            if r.returncode != 0:
                fail(f"pod {k}'s command failed ({r.returncode}): {local}\n{r.stderr}")
        subprocess.run([bin_, "sweep", sweep, "--out", f"{tmp}/all"], cwd=ROOT, check=True, capture_output=True)
        shards = sorted(str(p) for p in results.glob("shard-*"))
        subprocess.run([bin_, "merge", "--out", f"{tmp}/merged", *shards], cwd=ROOT, check=True, capture_output=True)
        for f in ["results.csv", "sweep.json"]:
            if Path(tmp, "all", f).read_bytes() != Path(tmp, "merged", f).read_bytes():
                fail(f"{f}: the merge of the {n} pods' shards differs from the unsharded sweep")
        rows = len(Path(tmp, "merged/results.csv").read_text().splitlines()) - 1
        print(f"ok: the container command for indices 0..{n - 1} (/bin/sh, no cluster) merges to the unsharded "
              f"sweep byte for byte ({rows} jobs)")


if __name__ == "__main__":
    main()
