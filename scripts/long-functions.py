#!/usr/bin/env python3
"""Lists the functions longer than a limit in C++ sources.

    scripts/long-functions.py [--root DIR] [--max N] [--check] [DIR...]

Scans the .cpp and .hpp files under DIR (default: common tools, relative to --root) with a
brace-matching pass over the text stripped of comments, string and character literals and
preprocessor lines. A function is a brace block at namespace or class scope whose header (the text
since the previous ';', '{' or '}') has a parameter list and is not a variable's initialiser; its
length counts the lines from the header's first line to the closing brace. Lambdas and nested
blocks count in their enclosing function.

A function may stay long when the comment block just above its header (or a line of the header)
holds `// long: <reason>`; such entries are listed as allowed.

Output: one line per function over --max (default 80): `LINES path:line name`, allowed ones
marked `(allowed: reason)`. With --check the exit code is 1 when a function over --max has no
`// long:` reason, 0 otherwise; 2 for bad arguments (a DIR that does not exist).
"""
import argparse
import os
import re
import sys

CONTAINERS = re.compile(r'^\s*(template\s*<.*>\s*)?((namespace|class|struct|union|enum)\b|extern\s+"[^"]*")', re.S)
LONG_TAG = re.compile(r'//\s*long:\s*(\S.*)')


def strip(text):
    """Blanks comments, string/char literals and preprocessor lines, keeping newlines and offsets."""
    out = list(text)
    i, n = 0, len(text)
    line_start = True

    def blank(a, b):
        for k in range(a, b):
            if out[k] != '\n':
                out[k] = ' '

    while i < n:
        c = text[i]
        if line_start and c == '#':
            j = i
            while j < n and text[j] != '\n':
                j += 2 if text[j] == '\\' and j + 1 < n else 1
            blank(i, min(j, n))
            i = j
            continue
        if c == '\n':
            line_start = True
            i += 1
            continue
        if not c.isspace():
            line_start = False
        if text.startswith('//', i):
            j = text.find('\n', i)
            j = n if j < 0 else j
            blank(i, j)
            i = j
        elif text.startswith('/*', i):
            j = text.find('*/', i + 2)
            j = n if j < 0 else j + 2
            blank(i, j)
            i = j
        elif c == 'R' and text.startswith('"', i + 1) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == '_')):
            m = re.match(r'R"([^()\\ ]{0,16})\(', text[i:])
            if not m:
                i += 1
                continue
            end = text.find(')' + m.group(1) + '"', i + m.end())
            j = n if end < 0 else end + len(m.group(1)) + 2
            blank(i + 1, j)
            i = j
        elif c in '"\'':
            if c == "'" and i > 0 and text[i - 1].isalnum() and i + 1 < n and text[i + 1].isalnum():
                i += 1  # a digit separator (1'000)
                continue
            j = i + 1
            while j < n and text[j] != c and text[j] != '\n':
                j += 2 if text[j] == '\\' else 1
            blank(i + 1, min(j, n))
            i = j + 1
        else:
            i += 1
    return ''.join(out)


def match_brace(s, i):
    """Index of the '}' matching the '{' at i."""
    depth = 0
    for j in range(i, len(s)):
        if s[j] == '{':
            depth += 1
        elif s[j] == '}':
            depth -= 1
            if depth == 0:
                return j
    return len(s) - 1


def top_level(header):
    """The header's characters outside parentheses and brackets."""
    depth, out = 0, []
    for ch in header:
        if ch in '([':
            depth += 1
        elif ch in ')]':
            depth -= 1
        elif depth == 0:
            out.append(ch)
    return ''.join(out)


def is_function_header(header):
    h = header.strip()
    if '(' not in h:
        return False
    outside = top_level(h)
    # A variable's initialiser (x = {...}, T x{...} has no parameter list before the brace) unless a
    # lambda is assigned or the header declares an operator.
    if re.search(r'(?<![=!<>+\-*/%&|^])=(?!=)', outside) and 'operator' not in h:
        return re.search(r'=\s*\[', h) is not None
    return h.rstrip().endswith((')', 'const', 'noexcept', 'override', 'final', 'mutable')) or \
        re.search(r'\)\s*(const|noexcept|override|final|mutable|\s)*(->\s*[\w:<>,\s*&]+)?$', h) is not None or \
        re.search(r'\)\s*(noexcept\s*)?:\s*[\w:]', h) is not None  # a constructor's initialiser list


def function_name(header):
    h = ' '.join(header.split())
    lam = re.search(r'(\w+)\s*=\s*\[', h)
    if lam:
        return lam.group(1)
    m = re.search(r'([~\w:]+(?:operator\s*[^\s(]+)?)\s*\(', h)
    return m.group(1) if m else h[:40].replace(' ', '_')


def scan(path):
    with open(path, encoding='utf-8', errors='replace') as f:
        raw = f.read()
    raw_lines = raw.split('\n')
    s = strip(raw)
    found = []

    def line_of(i):
        return s.count('\n', 0, i) + 1

    def walk(lo, hi):
        """Walks the container scope s[lo:hi]."""
        i = lo
        header_start = lo
        while i < hi:
            c = s[i]
            if c in ';}':
                header_start = i + 1
                i += 1
            elif c == '{':
                header = s[header_start:i]
                if CONTAINERS.match(header) and '(' not in top_level(header):
                    end = match_brace(s, i)
                    walk(i + 1, end)
                    i = end + 1
                    header_start = i
                elif is_function_header(header):
                    body = i
                    # A constructor's initialiser list: member{...} braces come before the body,
                    # which follows a ')' or '}'.
                    if re.search(r'\)\s*(noexcept\s*)?:(?!:)', header):
                        while True:
                            prev = s[:body].rstrip()
                            if prev.endswith((')', '}')) and not re.search(r'[\w>]\s*$', s[:body]):
                                break
                            if prev and (prev[-1].isalnum() or prev[-1] in '_>'):
                                end = match_brace(s, body)
                                nxt = s.find('{', end + 1)
                                if nxt < 0 or nxt >= hi:
                                    break
                                body = nxt
                                continue
                            break
                    end = match_brace(s, body)
                    first = line_of(header_start + (len(header) - len(header.lstrip())))
                    last = line_of(end)
                    found.append((last - first + 1, first, function_name(header), allowed_reason(raw_lines, first, line_of(body))))
                    i = end + 1
                    header_start = i
                else:
                    end = match_brace(s, i)
                    i = end + 1
            else:
                i += 1

    walk(0, len(s))
    return found


def allowed_reason(lines, first, body_line):
    """The reason of a `// long:` comment above the header (contiguous comment lines) or in it."""
    for k in range(first - 1, body_line):
        m = LONG_TAG.search(lines[k]) if 0 <= k < len(lines) else None
        if m:
            return m.group(1).strip()
    k = first - 2
    while k >= 0 and lines[k].strip().startswith(('//', 'template')):
        m = LONG_TAG.search(lines[k])
        if m:
            return m.group(1).strip()
        k -= 1
    return None


def main():
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('dirs', nargs='*', default=['common', 'tools'])
    ap.add_argument('--root', default='.')
    ap.add_argument('--max', type=int, default=80)
    ap.add_argument('--check', action='store_true')
    args = ap.parse_args()
    bad = 0
    rows = []
    for d in args.dirs:
        top = os.path.join(args.root, d)
        if not os.path.isdir(top):
            print(f'long-functions: no directory {top}', file=sys.stderr)
            return 2
        for dirpath, _, files in os.walk(top):
            for name in sorted(files):
                if not name.endswith(('.cpp', '.hpp')):
                    continue
                path = os.path.join(dirpath, name)
                for length, line, fn, reason in scan(path):
                    if length > args.max:
                        rows.append((length, os.path.relpath(path, args.root), line, fn, reason))
    for length, path, line, fn, reason in sorted(rows, reverse=True):
        note = f'  (allowed: {reason})' if reason else ''
        print(f'{length:5d} {path}:{line} {fn}{note}')
        if not reason:
            bad += 1
    if args.check:
        print(f'long-functions: {bad} function(s) over {args.max} lines without a "// long:" reason')
        return 1 if bad else 0
    return 0


if __name__ == '__main__':
    sys.exit(main())
