#!/usr/bin/env python3
"""Checks scripts/long-functions.py on sources whose function lengths are known.

    test_long_functions.py PATH/TO/long-functions.py

Each case writes a .cpp file into a temporary tree and compares the scanner's report (lines,
first line, name, allowed or not) and its --check exit code with what the source holds.
"""
import os
import subprocess
import sys
import tempfile


def body(n):
    """n statement lines."""
    return ''.join(f'  x += {i};\n' for i in range(n))


def function(name, lines, head='int ', tag=None):
    """A function of exactly `lines` lines (header line + body + closing brace)."""
    pre = f'// long: {tag}\n' if tag else ''
    return pre + f'{head}{name}(int x) {{\n' + body(lines - 3) + '  return x;\n}\n'


CASES = {
    # name: (source, expected rows [(lines, name, allowed)], expected --check exit code)
    'plain': (function('short_one', 80) + function('long_one', 81), [(81, 'long_one', False)], 1),
    'tagged': (function('kept', 120, tag='one table of the paper, row by row'), [(120, 'kept', True)], 0),
    'namespaces_and_classes': (
        'namespace a {\nnamespace {\nstruct S {\n' + function('method', 90, head='  int ') + '};\n}  // namespace\n'
        + function('S::outside', 85, head='int ') + '}  // namespace a\n',
        [(90, 'method', False), (85, 'S::outside', False)], 1),
    'braces_in_literals_and_comments': (
        'const char* k = "{{{";\n'
        'int f(int x) {\n  // } a brace in a comment\n  const char* s = "}}";\n  char c = \'}\';\n'
        '  const char* r = R"({ "raw": } )";\n' + body(84) + '  return x;\n}\n',
        [(91, 'f', False)], 1),
    'initialisers_are_not_functions': (
        'const int table[] = {\n' + ''.join(f'  {i},\n' for i in range(100)) + '};\n'
        'struct P { int a; };\nconst P p{\n' + ''.join('\n' for _ in range(90)) + '};\n',
        [], 0),
    'constructor_initialiser_list': (
        'struct C {\n  C(int a) : a_{a}, b_(a), v_{1, 2} {\n' + body(85) + '  }\n  int a_, b_; int v_[2];\n};\n',
        [(87, 'C', False)], 1),
    'lambda_at_namespace_scope_and_extern_c': (
        'const auto lam = [](int x) {\n' + body(90) + '  return x;\n};\n'
        'extern "C" {\n' + function('c_function', 82, head='int ') + '}\n',
        [(93, 'lam', False), (82, 'c_function', False)], 1),
    'preprocessor': ('#define BRACE {\n#if 0\n#endif\n' + function('after_macros', 81), [(81, 'after_macros', False)], 1),
}


def run(script, root, check):
    args = [sys.executable, script, '--root', root, '--max', '80'] + (['--check'] if check else []) + ['src']
    return subprocess.run(args, capture_output=True, text=True)


def parse(out):
    rows = []
    for line in out.splitlines():
        if line.startswith('long-functions:'):
            continue
        length, where, name = line.split()[:3]
        rows.append((int(length), name, '(allowed:' in line))
    return sorted(rows)


def main():
    script = sys.argv[1]
    failures = 0
    for case, (source, expected, code) in CASES.items():
        with tempfile.TemporaryDirectory() as root:
            os.makedirs(os.path.join(root, 'src'))
            with open(os.path.join(root, 'src', case + '.cpp'), 'w') as f:
                f.write(source)
            listed = run(script, root, False)
            checked = run(script, root, True)
            got = parse(listed.stdout)
            if got != sorted(expected) or listed.returncode != 0 or checked.returncode != code:
                failures += 1
                print(f'FAIL {case}: rows {got} (expected {sorted(expected)}), --check exit '
                      f'{checked.returncode} (expected {code}); stderr: {listed.stderr.strip()}')
            else:
                print(f'ok   {case}')
    with tempfile.TemporaryDirectory() as root:
        missing = run(script, root, True)
        if missing.returncode != 2 or 'no directory' not in missing.stderr:
            failures += 1
            print(f'FAIL missing directory: exit {missing.returncode}, stderr {missing.stderr.strip()}')
        else:
            print('ok   missing directory')
    return 1 if failures else 0


if __name__ == '__main__':
    sys.exit(main())
