"""Where the 3-D model's RK4 step spends its time: the bytecodes and float operations one
step executes, by section of the generated kernel (glider_dynamics.kernel3d), for the
configurations of bench/model3d_speed.py.

In pure Python the step's cost is, to a few per cent, proportional to the float operations
it executes (each one creates a float object) plus the loads and stores around them, so
this count says where a CPU second goes; ``python -m bench.model3d_profile`` prints it (it
is not part of ``bench.run``: tracing every bytecode is slow and the counts do not depend on
the machine). ``--source NAME`` prints the generated RK4 of that vehicle's configuration.
"""

import argparse
import collections
import dis
import linecache
import sys

from bench.model3d_speed import SUBSTEP, _cases

FLOAT_OPS = ('BINARY_OP', 'UNARY_NEGATIVE')
#: The generated code marks its sections with comment lines ``# -- <section>``; the four
#: stages' sections are counted together.
MARK = '# -- '
PREFIX = '<glider_dynamics.kernel3d'


def _sections(filename):
    """Section of each line of a generated kernel: {line number: name}."""
    out = {}
    name = 'call, set-up'
    for i, text in enumerate(linecache.getlines(filename), start=1):
        t = text.strip()
        if t.startswith(MARK):
            name = t[len(MARK):]
            if name.startswith('stage '):
                name = 'stage inputs'
        out[i] = name
    return out


def count(model, s0, u, pack):
    """Bytecodes and float operations of one RK4 step by section: {section: (ops, float)}."""
    kernel = model._kernel
    u = [float(c) for c in u]
    s = kernel.rk4(list(map(float, s0)), *u, SUBSTEP, 1, pack)   # variant built, ballast cached
    table = {}
    lines = {}
    counts = collections.Counter()
    floats = collections.Counter()

    def where(code, offset):
        key = (code, offset)
        if key not in table:
            if code.co_filename not in lines:
                lines[code.co_filename] = _sections(code.co_filename)
            secs = lines[code.co_filename]
            for ins in dis.get_instructions(code):
                line = ins.positions.lineno if ins.positions and ins.positions.lineno else 0
                sec = secs.get(line, 'call, set-up') if code.co_filename.startswith(PREFIX) \
                    else f'{code.co_name} (wrapper)'
                table[(code, ins.offset)] = (sec, ins.opname)
        return table[key]

    def local(frame, event, arg):
        if event == 'opcode':
            sec, op = where(frame.f_code, frame.f_lasti)
            counts[sec] += 1
            if op in FLOAT_OPS:
                floats[sec] += 1
        return local

    kfile = kernel.rk4.__code__.co_filename

    def tracer(frame, event, arg):
        name = frame.f_code.co_filename
        if not (name.startswith(PREFIX) or name == kfile):
            return None
        frame.f_trace_opcodes = True
        frame.f_trace_lines = False
        return local

    sys.settrace(tracer)
    try:
        kernel.rk4(s, *u, SUBSTEP, 1, pack)
    finally:
        sys.settrace(None)
    return {sec: (counts[sec], floats[sec]) for sec in counts}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--source', metavar='VEHICLE',
                        help='print the generated RK4 of this configuration and exit')
    args = parser.parse_args(argv)
    cases = _cases('python')
    if args.source:
        if args.source not in cases:
            print(f'model3d_profile: unknown vehicle {args.source!r} (one of '
                  f'{", ".join(cases)})', file=sys.stderr)
            return 2
        model, s0, u, servo, _ = cases[args.source]
        axes = (False, False, False) if servo is None else servo.axes
        forced = any(c != 0.0 for c, a in zip(u[:3], axes) if not a)
        print(model._kernel.source('rk4', axes, forced, u[3] != 0.0), end='')
        return 0
    import glider_dynamics.kernel3d as k3
    from glider_dynamics import GliderModel3D
    for name, (model, s0, u, servo, label) in cases.items():
        pack = None if servo is None else servo.packed()
        result = count(model, s0, u, pack)
        ops = sum(c for c, _ in result.values())
        flo = sum(f for _, f in result.values())
        print(f'{name} ({label}): {ops} bytecodes, {flo} float operations per RK4 step')
        # by section, on the kernel without the inlining of temporaries (which moves a
        # temporary's operations into the section that reads it)
        k3.INLINE = False
        try:
            plain = GliderModel3D(model.vehicle, current=model.current,
                                  displaced_mass=model.displaced_mass, form=model.form,
                                  hydrodynamics=model.hydrodynamics)
            result = count(plain, s0, u, pack)
        finally:
            k3.INLINE = True
        print(f'  by section (temporaries not inlined: '
              f'{sum(c for c, _ in result.values())} bytecodes):')
        for sec, (c, f) in sorted(result.items(), key=lambda kv: -kv[1][1]):
            print(f'  {f:5d} {100 * f / flo:5.1f} %  {c:5d} bytecodes  {sec}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
