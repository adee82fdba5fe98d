#!/usr/bin/env python3
"""FMPy reference checks of the ctrlgraph test FMUs.

    tests/fmi/reference.py FMU_DIR [--write-fixture PATH]

FMU_DIR is build.py's OUT_DIR (with fmi2/ and fmi3/).  For every good FMU:
fmpy.validation must report no problems; FMPy simulates it as Model Exchange
(CVode, tight tolerance) and as Co-Simulation (communication step 0.01 s), and
the results are compared with independent references:

  VanDerPol         SciPy solve_ivp (DOP853, rtol = atol = 1e-12)
  MassSpringDamper  closed-form step response for F = 1
  BouncingBall      analytic bounce times and the analytic parabolas

plus FMU-state round trips, the MassSpringDamper m <= 0 error and the Fail
FMU's failures.  One line per check; exits 1 on any failure.

--write-fixture PATH writes FMPy's Co-Simulation samples of every good FMU
(communication step 0.01 s) as JSON for the Rust side (format in README.md).
"""
import argparse
import ctypes
import json
import math
import os
import shutil
import sys
import tempfile

import numpy as np
import fmpy
from fmpy import read_model_description, extract, simulate_fmu
from fmpy.validation import validate_fmu
from scipy.integrate import solve_ivp

STEP = 0.01
ME_RTOL = 1e-10
MODELS = ['VanDerPol', 'BouncingBall', 'MassSpringDamper']
STOP = {'VanDerPol': 10.0, 'BouncingBall': 3.0, 'MassSpringDamper': 10.0}
# start values for the simulations (and the fixture)
START = {'VanDerPol': {}, 'BouncingBall': {}, 'MassSpringDamper': {'F': 1.0}}

# tolerances (absolute, on the states)
TOL = {
    ('VanDerPol', 'ME'): 1e-6,
    ('VanDerPol', 'CS'): 1e-9,
    ('MassSpringDamper', 'ME'): 1e-7,
    ('MassSpringDamper', 'CS'): 1e-10,
    ('BouncingBall', 'ME'): 1e-6,      # bounce times, s
    ('BouncingBall', 'CS'): 1e-9,      # bounce times, s
    ('BouncingBall', 'CS-traj'): 1e-9,  # h and v against the analytic parabolas
}

failures = []
n_checks = 0


def report(name, ok, detail):
    global n_checks
    n_checks += 1
    print('%s %s: %s' % ('PASS' if ok else 'FAIL', name, detail))
    if not ok:
        failures.append(name)


def check_err(name, err, tol, extra=''):
    ok = bool(np.isfinite(err)) and err <= tol
    report(name, ok, 'max |error| = %.3e (tolerance %.1e)%s' % (err, tol, extra))


def simulate(path, model, kind, **kw):
    args = dict(fmi_type='ModelExchange' if kind == 'ME' else 'CoSimulation',
                stop_time=STOP[model], output_interval=STEP, start_values=START[model])
    if kind == 'ME':
        args['relative_tolerance'] = ME_RTOL
    args.update(kw)
    return simulate_fmu(path, **args)


# ---------------------------------------------------------------- references

def vdp_reference(t):
    def f(_t, x):
        return [x[1], 1.0 * (1 - x[0] ** 2) * x[1] - x[0]]
    sol = solve_ivp(f, (0.0, t[-1]), [2.0, 0.0], method='DOP853', rtol=1e-12, atol=1e-12,
                    t_eval=t, dense_output=False)
    assert sol.success, sol.message
    return sol.y


def msd_reference(t, m=1.0, k=4.0, c=0.4, F=1.0):
    w0 = math.sqrt(k / m)
    zeta = c / (2 * math.sqrt(k * m))
    sigma = zeta * w0
    wd = w0 * math.sqrt(1 - zeta ** 2)
    x = F / k * (1 - np.exp(-sigma * t) * (np.cos(wd * t) + sigma / wd * np.sin(wd * t)))
    v = F / k * (w0 ** 2 / wd) * np.exp(-sigma * t) * np.sin(wd * t)
    return x, v


G, E, H0, VMIN = -9.81, 0.7, 1.0, 0.1


def bounce_reference(stop):
    """Analytic bounce times t_k and rebound speeds; the last entry is where the ball comes to rest."""
    g = abs(G)
    v1 = math.sqrt(2 * g * H0)
    t = math.sqrt(2 * H0 / g)
    times, speeds = [], []
    k = 1
    while t <= stop:
        vout = E ** k * v1
        times.append(t)
        speeds.append(vout if vout >= VMIN else 0.0)
        if vout < VMIN:
            break
        t = t + 2 * vout / g
        k += 1
    return times, speeds


def ball_trajectory(t, times, speeds):
    """Analytic h(t), v(t)."""
    h = np.empty_like(t)
    v = np.empty_like(t)
    for i, ti in enumerate(t):
        k = np.searchsorted(times, ti, side='right')  # bounces at or before ti
        if k == 0:
            tau = ti
            h[i] = H0 + 0.5 * G * tau ** 2
            v[i] = G * tau
        else:
            tau = ti - times[k - 1]
            s = speeds[k - 1]
            if s == 0.0:
                h[i], v[i] = 0.0, 0.0
            else:
                h[i] = s * tau + 0.5 * G * tau ** 2
                v[i] = s + G * tau
    return h, v


# ---------------------------------------------------------------- checks

def check_vdp(tag, path):
    for kind in ('ME', 'CS'):
        r = simulate(path, 'VanDerPol', kind)
        t = r['time']
        ref = vdp_reference(t)
        err = max(np.max(np.abs(r['x0'] - ref[0])), np.max(np.abs(r['x1'] - ref[1])))
        check_err('%s %s x0, x1 vs solve_ivp DOP853' % (tag, kind), err, TOL[('VanDerPol', kind)],
                  ', %d samples to t = %g, x(10) = (%.12f, %.12f)' % (len(t), t[-1], r['x0'][-1], r['x1'][-1]))


def check_msd(tag, path):
    for kind in ('ME', 'CS'):
        r = simulate(path, 'MassSpringDamper', kind)
        t = r['time']
        x, v = msd_reference(t)
        err = max(np.max(np.abs(r['x'] - x)), np.max(np.abs(r['v'] - v)))
        check_err('%s %s x, v vs closed-form step response (F = 1)' % (tag, kind), err,
                  TOL[('MassSpringDamper', kind)], ', %d samples, x(10) = %.12f' % (len(t), r['x'][-1]))


def bounces_me(r):
    """Bounce times from FMPy's ME result: event rows (same time twice) where v jumps up."""
    t, v = r['time'], r['v']
    out = []
    for i in range(1, len(t)):
        if t[i] == t[i - 1] and v[i] > v[i - 1]:
            out.append(t[i])
    return out


def bounces_cs(r):
    """Bounce times from CS samples: the touch-down time of the parabola through the last
    sample before each bounce (exact for this piecewise-parabolic motion)."""
    t, h, v = r['time'], r['h'], r['v']
    out = []
    for i in range(1, len(t)):
        if v[i] > v[i - 1] + 1e-12 or (v[i] == 0.0 and v[i - 1] < 0.0):
            p, w = h[i - 1], v[i - 1]
            tau = (w + math.sqrt(w * w - 2 * G * p)) / -G
            out.append(t[i - 1] + tau)
    return out


def check_ball(tag, path):
    times, speeds = bounce_reference(STOP['BouncingBall'])
    for kind in ('ME', 'CS'):
        r = simulate(path, 'BouncingBall', kind)
        got = bounces_me(r) if kind == 'ME' else bounces_cs(r)
        if len(got) != len(times):
            report('%s %s bounce times vs analytic' % (tag, kind), False,
                   'got %d bounces, expected %d (%s vs %s)' % (len(got), len(times), got, times))
            continue
        err = max(abs(a - b) for a, b in zip(got, times))
        check_err('%s %s bounce times vs analytic' % (tag, kind), err, TOL[('BouncingBall', kind)],
                  ', %d bounces, first %.12f s, at rest from %.12f s' % (len(times), got[0], got[-1]))
        rest = r['h'][-1] == 0.0 and r['v'][-1] == 0.0
        report('%s %s ball at rest at t = %g' % (tag, kind, r['time'][-1]), rest,
               'h = %r, v = %r' % (r['h'][-1], r['v'][-1]))
        if kind == 'CS':
            h, v = ball_trajectory(r['time'], times, speeds)
            err = max(np.max(np.abs(r['h'] - h)), np.max(np.abs(r['v'] - v)))
            check_err('%s CS h, v vs analytic parabolas' % tag, err, TOL[('BouncingBall', 'CS-traj')],
                      ', %d samples' % len(r['time']))


def check_validation(tag, path):
    problems = validate_fmu(path)
    report('%s fmpy.validation' % tag, not problems, '%d problems%s' % (len(problems), (': ' + '; '.join(problems)) if problems else ''))


def check_state_roundtrip(tag, path, model):
    """CS: step to 1 s, save the FMU state (and a serialized copy), step to 2 s, restore,
    step to 2 s again; the same from the deserialized copy and in a second instance given
    the saved state (a clone): bit-identical outputs."""
    md = read_model_description(path)
    unzip = extract(path)
    try:
        fmu = fmpy.instantiate_fmu(unzip, md, fmi_type='CoSimulation')
        vrs = [v.valueReference for v in md.modelVariables if v.causality == 'output']
        start = {v.name: v for v in md.modelVariables}
        vals = START[model]
        is2 = md.fmiVersion == '2.0'
        get = fmu.getReal if is2 else fmu.getFloat64
        set_ = fmu.setReal if is2 else fmu.setFloat64
        if is2:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        else:
            fmu.enterInitializationMode(startTime=0.0)
        for name, val in vals.items():
            set_([start[name].valueReference], [val])
        fmu.exitInitializationMode()
        t = 0.0
        n = 0
        def run_to(n_end):
            nonlocal t, n
            while n < n_end:
                fmu.doStep(currentCommunicationPoint=t, communicationStepSize=(n + 1) * STEP - t)
                n += 1
                t = n * STEP
        run_to(100)
        state = fmu.getFMUState()
        blob = fmu.serializeFMUState(state)
        run_to(200)
        first = get(vrs)
        fmu.setFMUState(state)
        t, n = 1.0, 100
        run_to(200)
        second = get(vrs)
        state2 = fmu.deSerializeFMUstate(blob) if is2 else fmu.deserializeFMUState(blob)
        fmu.setFMUState(state2)
        t, n = 1.0, 100
        run_to(200)
        third = get(vrs)
        # clone: a second instance takes the first one's state at 1 s
        clone = fmpy.instantiate_fmu(unzip, md, fmi_type='CoSimulation')
        clone.setFMUState(state)
        fmu_main = fmu
        fmu = clone
        t, n = 1.0, 100
        run_to(200)
        fourth = get(vrs)
        clone.freeInstance()
        fmu = fmu_main
        fmu.freeFMUState(state)
        fmu.freeFMUState(state2)
        fmu.terminate()
        fmu.freeInstance()
        ok = list(first) == list(second) == list(third) == list(fourth)
        # the documented driving protocol reproduces FMPy's CS samples bit for bit
        r = simulate(path, model, 'CS')
        names = [v.name for v in md.modelVariables if v.causality == 'output']
        i = int(np.argmin(np.abs(r['time'] - 2.0)))
        fmpy_at_2 = [float(r[nm][i]) for nm in names]
        report('%s CS doStep(t_n, t_{n+1} - t_n) loop equals FMPy bit for bit at t = 2 s' % tag,
               fmpy_at_2 == list(first), 'FMPy %r, own loop %r' % (fmpy_at_2, list(first)))
        report('%s CS Get/Set/Serialize FMU state round trip and clone' % tag, ok,
               'outputs at t = 2 s: %r, after restore %r, after deserialize %r, clone %r'
               % (list(first), list(second), list(third), list(fourth)))
    finally:
        shutil.rmtree(unzip, ignore_errors=True)


class Log:
    def __init__(self, fmi2):
        self.messages = []
        if fmi2:
            def cb(env, instance, status, category, message):
                self.messages.append((status, message.decode(errors='replace')))
        else:
            def cb(env, status, category, message):
                self.messages.append((status, message.decode(errors='replace')))
        self.cb = cb


def expect_failure(name, fn, log, needle):
    try:
        fn()
    except Exception as e:  # FMPy raises on fmi2Error / fmi3Error
        msgs = [m for s, m in log.messages if needle in m]
        report(name, bool(msgs), 'FMPy raised "%s"; logged: %r' % (e, msgs[:1] or log.messages[-1:]))
        return
    report(name, False, 'no error raised')


def check_msd_bad_mass(tag, path, fmi2):
    for kind in ('ME', 'CS'):
        log = Log(fmi2)
        expect_failure('%s %s m = -1 rejected at exit initialization' % (tag, kind),
                       lambda: simulate(path, 'MassSpringDamper', kind, start_values={'m': -1.0}, logger=log.cb),
                       log, 'm must be positive, got -1')


def check_fail(path):
    for kind in ('ME', 'CS'):
        log = Log(True)
        expect_failure('fmi2/Fail %s fails at fail_time = 0.5' % kind,
                       lambda: simulate_fmu(path, fmi_type='ModelExchange' if kind == 'ME' else 'CoSimulation',
                                            stop_time=1.0, output_interval=STEP, logger=log.cb),
                       log, 'Fail: failing on purpose at t = ')


def check_bad(fmu_dir):
    """The malformed FMUs are malformed in the intended way (and only that way)."""
    import zipfile
    bad = os.path.join(fmu_dir, 'bad')
    p = os.path.join(bad, 'not_a_zip.fmu')
    report('bad/not_a_zip.fmu is not a zip', os.path.isfile(p) and not zipfile.is_zipfile(p), '%d bytes' % os.path.getsize(p))
    with zipfile.ZipFile(os.path.join(bad, 'zip_slip.fmu')) as z:
        names = z.namelist()
    report('bad/zip_slip.fmu has an entry escaping the extraction directory', '../../evil.txt' in names, repr(names))
    try:
        read_model_description(os.path.join(bad, 'xml_bomb.fmu'))
        report('bad/xml_bomb.fmu refused by FMPy (lxml)', False, 'parsed')
    except Exception as e:
        report('bad/xml_bomb.fmu refused by FMPy (lxml)', 'amplification' in str(e) or 'entit' in str(e).lower(), str(e)[:120])
    with zipfile.ZipFile(os.path.join(bad, 'no_binary.fmu')) as z:
        names = z.namelist()
    md = read_model_description(os.path.join(bad, 'no_binary.fmu'))
    report('bad/no_binary.fmu: valid description, no binaries/', md.fmiVersion == '2.0' and not any(n.startswith('binaries/') for n in names), repr(names))
    md = read_model_description(os.path.join(bad, 'fmi1.fmu'))
    report('bad/fmi1.fmu declares fmiVersion 1.0', md.fmiVersion == '1.0', 'fmiVersion=%s' % md.fmiVersion)
    p = os.path.join(bad, 'lying.fmu')
    problems = validate_fmu(p)
    report('bad/lying.fmu description itself valid', not problems, '%d problems' % len(problems))
    log = Log(True)
    expect_failure('bad/lying.fmu: the binary rejects the declared output vr 99',
                   lambda: simulate_fmu(p, fmi_type='CoSimulation', stop_time=0.1, output_interval=STEP, logger=log.cb),
                   log, 'invalid value reference 99')


def raw(fmu, name, *args):
    """call fmi2<name> / fmi3<name> directly (FMPy offers no wrapper for the wrong interface type);
    raise like FMPy does when the status is Error"""
    prefix = 'fmi2' if isinstance(fmu, fmpy.fmi2._FMU2) else 'fmi3'
    fn = getattr(fmu.dll, prefix + name)
    fn.restype = ctypes.c_int
    status = fn(ctypes.c_void_p(fmu.component), *args)
    if status >= 3:
        raise fmpy.fmi1.FMICallException(prefix + name, status)


def check_state_machine(tag, path):
    """Invalid value references and calls in the wrong state return Error (FMPy raises), never crash;
    a saved FMU state restores an instance after an error."""
    md = read_model_description(path)
    unzip = extract(path)
    is2 = md.fmiVersion == '2.0'
    results = []
    try:
        def fresh(kind, init=True):
            fmu = fmpy.instantiate_fmu(unzip, md, fmi_type=kind, logger=(lambda *a: None))
            if init:
                if is2:
                    fmu.setupExperiment(startTime=0.0)
                    fmu.enterInitializationMode()
                else:
                    fmu.enterInitializationMode(startTime=0.0)
                fmu.exitInitializationMode()
            return fmu
        get = (lambda f, v: f.getReal(v)) if is2 else (lambda f, v: f.getFloat64(v))
        set_ = (lambda f, v, x: f.setReal(v, x)) if is2 else (lambda f, v, x: f.setFloat64(v, x))
        buf = lambda n: np.zeros(n).ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        der = (lambda f: f.getDerivatives(buf(2), 2)) if is2 else (lambda f: f.getContinuousStateDerivatives(buf(2), 2))
        upd = (lambda f: f.newDiscreteStates()) if is2 else (lambda f: f.updateDiscreteStates())
        step = lambda f: f.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.01)
        cases = [
            ('get invalid vr 42', 'CoSimulation', True, lambda f: get(f, [42])),
            ('set derivative vr 2', 'CoSimulation', False, lambda f: set_(f, [2], [1.0])),
            ('set fixed mu after initialization', 'CoSimulation', True, lambda f: set_(f, [4], [2.0])),
            ('set state x0 after initialization', 'CoSimulation', True, lambda f: set_(f, [0], [2.0])),
            ('doStep before initialization', 'CoSimulation', False, step),
            ('doStep with a wrong communication point', 'CoSimulation', True,
             lambda f: f.doStep(currentCommunicationPoint=5.0, communicationStepSize=0.01)),
            ('doStep with step size 0', 'CoSimulation', True,
             lambda f: f.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.0)),
            ('doStep on a Model Exchange instance', 'ModelExchange', True,
             lambda f: raw(f, 'DoStep', ctypes.c_double(0.0), ctypes.c_double(0.01), ctypes.c_int(0)) if is2 else
             raw(f, 'DoStep', ctypes.c_double(0.0), ctypes.c_double(0.01), ctypes.c_bool(False),
                 *[ctypes.byref(ctypes.c_bool()) for _ in range(3)], ctypes.byref(ctypes.c_double()))),
            ('exit initialization twice', 'CoSimulation', True, lambda f: f.exitInitializationMode()),
            ('continuous states on a Co-Simulation instance', 'CoSimulation', True,
             lambda f: raw(f, 'GetContinuousStates', buf(2), ctypes.c_size_t(2))),
            ('derivatives before initialization', 'ModelExchange', False, der),
            ('set continuous states before initialization', 'ModelExchange', False,
             lambda f: f.setContinuousStates(buf(2), 2)),
            ('wrong number of states', 'ModelExchange', True,
             lambda f: f.getContinuousStates(buf(3), 3)),
            ('completed integrator step in event mode', 'ModelExchange', True, lambda f: f.completedIntegratorStep()),
            ('discrete states update in continuous-time mode', 'ModelExchange', True,
             lambda f: (f.enterContinuousTimeMode(), upd(f))),
        ]
        for name, kind, init, call in cases:
            fmu = fresh(kind, init)
            try:
                call(fmu)
                results.append((name, False))
            except fmpy.fmi1.FMICallException:  # the FMU returned Error (not a Python-side failure)
                results.append((name, True))
            fmu.freeInstance()
        # wrong GUID / instantiation token
        import copy
        md2 = copy.copy(md)
        md2.guid = '{wrong}'
        try:
            fmpy.instantiate_fmu(unzip, md2, fmi_type='CoSimulation', logger=(lambda *a: None))
            results.append(('instantiate with a wrong token', False))
        except Exception:
            results.append(('instantiate with a wrong token', True))
        # restore after an error from a saved state
        fmu = fresh('CoSimulation')
        state = fmu.getFMUState()
        try:
            fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=-1.0)
        except Exception:
            pass
        try:
            fmu.setFMUState(state)
            step(fmu)
            results.append(('SetFMUState after an error, then doStep', True))
        except Exception:
            results.append(('SetFMUState after an error, then doStep', False))
        fmu.freeFMUState(state)
        fmu.freeInstance()
    finally:
        shutil.rmtree(unzip, ignore_errors=True)
    bad = [n for n, ok in results if not ok]
    report('%s state machine and value reference errors' % tag, not bad,
           '%d cases, %d not rejected%s' % (len(results), len(bad), (': ' + ', '.join(bad)) if bad else ''))


def write_fixture(fmu_dir, path):
    out = {
        'generator': 'tests/fmi/reference.py with FMPy %s' % fmpy.__version__,
        'communication_step': STEP,
        'note': 'FMPy Co-Simulation: doStep(t_n, t_{n+1} - t_n) with t_n = n * communication_step; '
                'samples at t_0 = 0 (after initialization) and after every doStep',
        'fmus': {},
    }
    for version in ('fmi2', 'fmi3'):
        for model in MODELS:
            p = os.path.join(fmu_dir, version, model + '.fmu')
            md = read_model_description(p)
            r = simulate(p, model, 'CS')
            names = [n for n in r.dtype.names if n != 'time']
            out['fmus']['%s/%s' % (version, model)] = {
                'fmu': '%s/%s.fmu' % (version, model),
                'fmi_version': md.fmiVersion,
                'stop_time': STOP[model],
                'start_values': START[model],
                'outputs': names,
                'time': [float(x) for x in r['time']],
                'values': {n: [float(x) for x in r[n]] for n in names},
            }
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(path, 'w') as f:
        json.dump(out, f, indent=1, sort_keys=True)
        f.write('\n')
    print('wrote fixture %s (%d FMUs)' % (path, len(out['fmus'])))


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument('fmu_dir')
    ap.add_argument('--write-fixture', metavar='PATH')
    a = ap.parse_args()
    print('FMPy %s, NumPy %s' % (fmpy.__version__, np.__version__))
    for version in ('fmi2', 'fmi3'):
        for model in MODELS:
            path = os.path.join(a.fmu_dir, version, model + '.fmu')
            tag = '%s/%s' % (version, model)
            if not os.path.isfile(path):
                report(tag, False, 'missing %s' % path)
                continue
            check_validation(tag, path)
            {'VanDerPol': check_vdp, 'MassSpringDamper': check_msd, 'BouncingBall': check_ball}[model](tag, path)
            check_state_roundtrip(tag, path, model)
            if model == 'VanDerPol':
                check_state_machine(tag, path)
            if model == 'MassSpringDamper':
                check_msd_bad_mass(tag, path, version == 'fmi2')
    fail_path = os.path.join(a.fmu_dir, 'fmi2', 'Fail.fmu')
    check_validation('fmi2/Fail', fail_path)
    check_fail(fail_path)
    check_bad(a.fmu_dir)
    if a.write_fixture:
        write_fixture(a.fmu_dir, a.write_fixture)
    print('reference.py: %d checks, %d failed%s' % (n_checks, len(failures), (': ' + ', '.join(failures)) if failures else ''))
    return 1 if failures else 0


if __name__ == '__main__':
    sys.exit(main())
