"""Where the 3-D model's RK4 step spends its time: the bytecodes and float operations one
step executes, by section of the kernel (glider_dynamics.model3d._make_kernel), for the
configurations of bench/model3d_speed.py.

In pure Python the step's cost is, to a few per cent, proportional to the float operations
it executes (each one creates a float object) plus the loads and stores around them, so
this count says where a CPU second goes; ``python -m bench.model3d_profile`` prints it (it
is not part of ``bench.run``: tracing every bytecode is slow and the counts do not depend on
the machine).
"""

import collections
import dis
import sys

from bench.model3d_speed import SUBSTEP, _cases

#: Sections of the kernel's right-hand side, each from the first line containing its marker
#: to the next section's (in source order).
SECTIONS = (
    ('call, ballast check, servo setting', 'def core('),
    ('dr_p/dt (14), servo axes', '# moving-mass velocity relative to the body'),
    ('attitude: R, b\' = R v, q\'', '        # attitude'),
    ('water forces and moments', '# water forces and moments'),
    ('momenta, F_bar and T_bar', '# momenta of the vehicle-fluid system'),
    ('(v\', Omega\') = K^-1 (F_bar, T_bar)', '            v1d = k00 * F1'),
    ('servo: e and g', '# Relative acceleration of the mass without'),
    ('servo: A_c = I/m_bar + Y K^-1 Y\'', '                # response() by blocks'),
    ('servo: solve A_c u_S = g', "# A_c u_S = g by A_c = L D L'"),
    ('servo: (v\', Omega\') -= K^-1 Y\' u_S', 'T1s, T2s, T3s = '),
    ('return', '        return (xd, yd, zd'),
)
FLOAT_OPS = ('BINARY_OP', 'UNARY_NEGATIVE')


def _section_lines(module_file):
    lines = open(module_file).read().splitlines()
    start = next(i for i, text in enumerate(lines) if 'def core(' in text)
    marks = []
    for name, marker in SECTIONS:
        i = next(j for j in range(start, len(lines)) if marker in lines[j])
        marks.append((i + 1, name))
        start = i
    return marks


def count(model, s0, u, pack):
    """Bytecodes and float operations of one RK4 step by section: {section: (ops, float)}."""
    import glider_dynamics.model3d as m3
    marks = _section_lines(m3.__file__)
    kernel = model._kernel
    s = kernel.rk4(list(map(float, s0)), *u, SUBSTEP, 1, pack)     # ballast terms cached
    table = {}
    counts = collections.Counter()
    floats = collections.Counter()

    def where(code, offset):
        key = (code, offset)
        if key not in table:
            for ins in dis.get_instructions(code):
                line = ins.positions.lineno if ins.positions and ins.positions.lineno else 0
                if code.co_name == 'core':
                    sec = [name for first, name in marks if first <= line][-1:] or ['core']
                    sec = sec[0]
                else:
                    sec = f'{code.co_name} (RK4 stages, sum, normalisation)' \
                        if code.co_name == 'rk4' else code.co_name
                table[(code, ins.offset)] = (sec, ins.opname)
        return table[key]

    def local(frame, event, arg):
        if event == 'opcode':
            sec, op = where(frame.f_code, frame.f_lasti)
            counts[sec] += 1
            if op in FLOAT_OPS:
                floats[sec] += 1
        return local

    def tracer(frame, event, arg):
        if frame.f_code.co_filename != m3.__file__:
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


def main():
    for name, (model, s0, u, servo, label) in _cases().items():
        pack = None if servo is None else servo.packed()
        result = count(model, s0, u, pack)
        ops = sum(c for c, _ in result.values())
        flo = sum(f for _, f in result.values())
        print(f'{name} ({label}): {ops} bytecodes, {flo} float operations per RK4 step')
        for sec, (c, f) in sorted(result.items(), key=lambda kv: -kv[1][1]):
            print(f'  {f:5d} {100 * f / flo:5.1f} %  {c:5d} bytecodes  {sec}')


if __name__ == '__main__':
    main()
