#!/usr/bin/env python3
"""Build the ctrlgraph test FMUs: tests/fmi/build.py OUT_DIR

Compiles every FMU's shared library with ${CC:-cc} (one compilation unit per
FMU, sources/<id>.c, which defines MODEL_SOURCE and includes src/fmi2.c or
src/fmi3.c) and packs it with its
hand-written modelDescription.xml (tests/fmi/models/<Model>/fmi{2,3}/) and
its C sources into OUT_DIR/fmi2/<Model>.fmu and OUT_DIR/fmi3/<Model>.fmu.
Also writes the malformed FMUs of the importer's error tests into OUT_DIR/bad/.

Only the standard library.  Deterministic: fixed zip timestamps and modes,
sorted entries.  Exits non-zero with a message if the compiler fails.
"""
import os
import random
import shlex
import subprocess
import sys
import tempfile
import zipfile

HERE = os.path.dirname(os.path.abspath(__file__))
SRC = os.path.join(HERE, 'src')
INCLUDE = os.path.join(HERE, 'include')
MODELS = os.path.join(HERE, 'models')

# model identifier -> model source file, FMI versions
FMUS = [
    ('VanDerPol', 'vanderpol.c', (2, 3)),
    ('BouncingBall', 'bouncingball.c', (2, 3)),
    ('MassSpringDamper', 'massspringdamper.c', (2, 3)),
    ('Fail', 'fail.c', (2,)),
]
PLATFORM = {2: 'linux64', 3: 'x86_64-linux'}
DATE = (1980, 1, 1, 0, 0, 0)


def die(msg):
    sys.stderr.write('build.py: error: %s\n' % msg)
    sys.exit(1)


def unit(model_id, source, version):
    """The FMU's one compilation unit, sources/<id>.c: the model file inside the wrapper."""
    return ('/* %s, FMI %d.0: the FMU is this one file compiled with the FMI %d headers\n'
            ' * on the include path, e.g.\n'
            ' *   cc -shared -fPIC -std=c99 -I<fmi%d headers> %s.c -o %s.so -lm */\n'
            '#define MODEL_SOURCE "%s"\n'
            '#include "fmi%d.c"\n' % (model_id, version, version, version, model_id, model_id, source, version)).encode()


def compile_fmu(model_id, source, version, tmp):
    cc = shlex.split(os.environ.get('CC') or 'cc')
    out = os.path.join(tmp, 'fmi%d-%s.so' % (version, model_id))
    src = os.path.join(tmp, 'fmi%d-%s' % (version, model_id), model_id + '.c')
    os.makedirs(os.path.dirname(src), exist_ok=True)
    with open(src, 'wb') as f:
        f.write(unit(model_id, source, version))
    cmd = cc + ['-shared', '-fPIC', '-O2', '-std=c99', '-Wall', '-Werror',
                '-I', os.path.join(INCLUDE, 'fmi%d' % version), '-I', SRC,
                src, '-o', out, '-lm']
    try:
        r = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)
    except OSError as e:
        die('cannot run the C compiler %r: %s' % (cc[0], e))
    if r.returncode != 0:
        sys.stderr.write(r.stdout.decode(errors='replace'))
        die('compiling %s (FMI %d) failed (exit %d): %s' % (model_id, version, r.returncode, ' '.join(shlex.quote(c) for c in cmd)))
    with open(out, 'rb') as f:
        return f.read()


def read(path):
    with open(path, 'rb') as f:
        return f.read()


def write_zip(path, entries):
    """entries: {name: bytes}; written sorted, with fixed metadata."""
    os.makedirs(os.path.dirname(path), exist_ok=True)
    tmp = path + '.tmp'
    with zipfile.ZipFile(tmp, 'w') as z:
        for name in sorted(entries):
            info = zipfile.ZipInfo(name, date_time=DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info.external_attr = (0o644 & 0xFFFF) << 16
            info.create_system = 3
            z.writestr(info, entries[name], compresslevel=9)
    os.replace(tmp, path)


BUILD_DESCRIPTION = '''<?xml version="1.0" encoding="UTF-8"?>
<fmiBuildDescription fmiVersion="3.0">
  <BuildConfiguration modelIdentifier="%s">
    <SourceFileSet language="C99">
      <SourceFile name="%s.c"/>
    </SourceFileSet>
  </BuildConfiguration>
</fmiBuildDescription>
'''


def sources(model_id, model_source, version):
    names = ['fmi%d.c' % version, 'common.h', 'engine.h', model_source]
    e = {'sources/' + n: read(os.path.join(SRC, n)) for n in names}
    e['sources/%s.c' % model_id] = unit(model_id, model_source, version)
    if version == 3:
        e['sources/buildDescription.xml'] = (BUILD_DESCRIPTION % (model_id, model_id)).encode()
    return e


def description(model_id, version):
    return read(os.path.join(MODELS, model_id, 'fmi%d' % version, 'modelDescription.xml'))


def bad_fmus(out, vdp2_md, vdp2_so):
    bad = os.path.join(out, 'bad')
    os.makedirs(bad, exist_ok=True)
    binary = {'binaries/linux64/VanDerPol.so': vdp2_so}

    # random bytes (fixed seed), not a zip archive
    rnd = random.Random(20261222)
    data = bytes(rnd.getrandbits(8) for _ in range(4096))
    if data[:2] == b'PK':
        data = b'XX' + data[2:]
    tmp = os.path.join(bad, 'not_a_zip.fmu.tmp')
    with open(tmp, 'wb') as f:
        f.write(data)
    os.replace(tmp, os.path.join(bad, 'not_a_zip.fmu'))

    # an entry that escapes the extraction directory, beside a valid FMU
    e = {'modelDescription.xml': vdp2_md, '../../evil.txt': b'this file must never be extracted\n'}
    e.update(binary)
    write_zip(os.path.join(bad, 'zip_slip.fmu'), e)

    # billion laughs: nested entities expanding to 10^9 "lol"s
    ents = ['<!ENTITY lol "lol">']
    for i in range(1, 10):
        prev = 'lol' if i == 1 else 'lol%d' % (i - 1)
        ents.append('<!ENTITY lol%d "%s">' % (i, ('&%s;' % prev) * 10))
    md = vdp2_md.decode()
    head, rest = md.split('\n', 1)
    bomb = head + '\n<!DOCTYPE fmiModelDescription [\n  ' + '\n  '.join(ents) + '\n]>\n' + rest
    bomb = bomb.replace('modelName="VanDerPol"', 'modelName="&lol9;"', 1)
    e = {'modelDescription.xml': bomb.encode()}
    e.update(binary)
    write_zip(os.path.join(bad, 'xml_bomb.fmu'), e)

    # valid description, no binaries/
    write_zip(os.path.join(bad, 'no_binary.fmu'), {'modelDescription.xml': vdp2_md})

    # FMI 1.0 (not supported by the importer)
    fmi1 = b'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="1.0" modelName="VanDerPol" modelIdentifier="VanDerPol"
  guid="{ctrlgraph-tests-fmi-VanDerPol-1}" generationTool="ctrlgraph tests/fmi"
  numberOfContinuousStates="2" numberOfEventIndicators="0">
  <ModelVariables>
    <ScalarVariable name="x0" valueReference="0" causality="output"><Real start="2" fixed="true"/></ScalarVariable>
    <ScalarVariable name="x1" valueReference="1" causality="output"><Real start="0" fixed="true"/></ScalarVariable>
  </ModelVariables>
</fmiModelDescription>
'''
    e = {'modelDescription.xml': fmi1}
    e.update(binary)
    write_zip(os.path.join(bad, 'fmi1.fmu'), e)

    # the description declares an output "ghost" (vr 99) the binary rejects
    md = vdp2_md.decode()
    ghost = ('    <!-- index 7: not in the binary -->\n'
             '    <ScalarVariable name="ghost" valueReference="99" description="declared here, unknown to the binary" '
             'causality="output" variability="continuous" initial="calculated">\n'
             '      <Real/>\n'
             '    </ScalarVariable>\n'
             '  </ModelVariables>')
    md = md.replace('  </ModelVariables>', ghost, 1)
    md = md.replace('    </Outputs>', '      <Unknown index="7"/>\n    </Outputs>', 1)
    md = md.replace('    </InitialUnknowns>', '      <Unknown index="7"/>\n    </InitialUnknowns>', 1)
    e = {'modelDescription.xml': md.encode()}
    e.update(binary)
    write_zip(os.path.join(bad, 'lying.fmu'), e)


def main(argv):
    if len(argv) != 2:
        sys.stderr.write('usage: tests/fmi/build.py OUT_DIR\n')
        return 2
    out = argv[1]
    built = []
    with tempfile.TemporaryDirectory(prefix='ctrlgraph-fmi-') as tmp:
        vdp2 = None
        for model_id, source, versions in FMUS:
            for version in versions:
                so = compile_fmu(model_id, source, version, tmp)
                md = description(model_id, version)
                e = {'modelDescription.xml': md,
                     'binaries/%s/%s.so' % (PLATFORM[version], model_id): so}
                e.update(sources(model_id, source, version))
                path = os.path.join(out, 'fmi%d' % version, model_id + '.fmu')
                write_zip(path, e)
                built.append(path)
                if model_id == 'VanDerPol' and version == 2:
                    vdp2 = (md, so)
        bad_fmus(out, *vdp2)
    for p in built:
        print('built', p)
    print('built', len(os.listdir(os.path.join(out, 'bad'))), 'bad FMUs in', os.path.join(out, 'bad'))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
