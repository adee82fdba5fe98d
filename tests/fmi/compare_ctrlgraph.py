#!/usr/bin/env python3
"""ctrlgraph against FMPy, co-simulation: for every FMU in FMPy's CS fixture (reference.py --write-fixture),
run it in a diagram as `Fmu(interface: "cs")` with the fixture's start values (inputs through Constant blocks,
parameters through `params`) and compare every output at every sample with FMPy's.

usage: tests/fmi/compare_ctrlgraph.py CTRLGRAPH FMU_DIR FIXTURE WORK_DIR

The block calls doStep(t_n, t_{n+1} - t_n) with t_n = n * period, as FMPy 0.3.22 does (tests/fmi/README.md), so
the samples agree bit for bit (the check allows no difference; it reports the largest one).
Standard library only. One line per FMU; exits 1 on any failure.
"""
import csv
import json
import os
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile

TOL = 0.0


def causalities(fmu):
    with zipfile.ZipFile(fmu) as z:
        root = ET.fromstring(z.read('modelDescription.xml'))
    out = {}
    for v in root.find('ModelVariables'):
        out[v.get('name')] = v.get('causality', 'local')
    return out


def main(argv):
    if len(argv) != 5:
        sys.stderr.write(__doc__)
        return 2
    ctrlgraph, fmu_dir, fixture, work = argv[1:]
    fx = json.load(open(fixture))
    step = fx['communication_step']
    failed = []
    for key, f in sorted(fx['fmus'].items()):
        fmu = os.path.abspath(os.path.join(fmu_dir, f['fmu']))
        caus = causalities(fmu)
        blocks = []
        wires = []
        params = []
        for name, value in sorted(f['start_values'].items()):
            if caus.get(name) == 'input':
                blocks.append('"in_%s": Constant(value: [%r])' % (name, float(value)))
                wires.append('("in_%s.y", "fmu.%s")' % (name, name))
            else:
                params.append('"%s": %r' % (name, float(value)))
        # Inputs the fixture leaves at their start values: FMPy never sets them; here a Constant of the start.
        with zipfile.ZipFile(fmu) as z:
            root = ET.fromstring(z.read('modelDescription.xml'))
        for v in root.find('ModelVariables'):
            n = v.get('name')
            if v.get('causality') == 'input' and n not in f['start_values']:
                el = v if f['fmi_version'].startswith('3') else list(v)[0]
                blocks.append('"in_%s": Constant(value: [%r])' % (n, float(el.get('start', '0'))))
                wires.append('("in_%s.y", "fmu.%s")' % (n, n))
        blocks.append('"fmu": Fmu(path: "%s", interface: "cs", params: {%s})' % (fmu, ', '.join(params)))
        probes = ', '.join('"fmu.%s"' % o for o in f['outputs'])
        diagram = 'Diagram(name: "cmp", period: %r, blocks: {%s}, wires: [%s], probes: [%s])' % (
            step, ', '.join(blocks), ', '.join(wires), probes)
        d = os.path.join(work, key.replace('/', '_'))
        os.makedirs(d, exist_ok=True)
        path = os.path.join(d, 'diagram.ron')
        open(path, 'w').write(diagram)
        n = len(f['time'])
        r = subprocess.run([ctrlgraph, 'run', path, '--duration', repr(f['stop_time'] + step / 2), '--out', d],
                           capture_output=True, text=True)
        if r.returncode != 0:
            print('FAIL %s: ctrlgraph run failed: %s' % (key, r.stderr.strip()[-500:]))
            failed.append(key)
            continue
        rows = list(csv.DictReader(open(os.path.join(d, 'log.csv'))))
        worst, where, m = 0.0, None, min(n, len(rows))
        for k in range(m):
            if abs(float(rows[k]['t']) - f['time'][k]) > 1e-9:
                where = 'time %s vs %s' % (rows[k]['t'], f['time'][k])
                worst = float('inf')
                break
            for o in f['outputs']:
                e = abs(float(rows[k]['fmu.%s[0]' % o]) - f['values'][o][k])
                if e > worst:
                    worst, where = e, '%s at t = %s' % (o, f['time'][k])
        ok = worst <= TOL and m >= n - 1
        print('%s %s: %d samples, max |ctrlgraph - FMPy| = %.3e (%s)' % (
            'PASS' if ok else 'FAIL', key, m, worst, where or 'everywhere equal'))
        if not ok:
            failed.append(key)
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
