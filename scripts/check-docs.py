#!/usr/bin/env python3
"""Checks the statements of README.md and docs/*.md that can drift from the code.

    scripts/check-docs.py [--root DIR] [--bin DIR] [--targets "a,b,c"] [-v]

1. Log texts. A quoted text (`...` or "...") outside code blocks is a log text when
   - just before it (same line, or the line above for a quote that opens a line) stand "logs",
     "logged", "prints", "says" or "warns" and at most 30 characters of words, or the word
     "warning", "error", "stderr" or "stdout"; then ":", "(" or "e.g." may follow; or
   - it follows another log text of the same line, separated only by ",", ";", "and", "or",
     "then"; or
   - it stands in the column named "logs" (or "log", "message") of a Markdown table;
   except when another program is named just before it (this line and the one above: Fast DDS,
   DSDP, CVODE, SQLite, podman, docker, gnuplot, CLI11): that program's texts are not ours.
   Each must occur in the code (common/ services/ tools/ bench/ scripts/): the text is cut into
   fragments at placeholders ({...}, <...>, "...", "…", numbers, one-letter words, and words in
   capitals such as N, ID, FILE), and every fragment of three or more characters must be in a
   source file (a message may be assembled from pieces in several).
2. Command lines. In fenced or indented code blocks, a line (or a command after "&&", ";" or a
   spaced "|"), and in prose a backticked text (`tsmpc-X` alone is a name, not checked), whose
   first word, after VAR=value prefixes and "bash", is build*/bin/NAME, tsmpc-*,
   tsmpcctl, scripts/* or bench/*.sh:
   - our programs (tsmpc*, from --bin): `NAME [subcommand...] --help` must list the subcommand
     chain and every option used on the line (CLI11's help: Options and Subcommands);
   - the benchmarks (build*/bin/X with bench/X.cpp): every option must be a string literal of
     bench/X.cpp (they take no --help, some would run the benchmark; so no binary is needed);
   - scripts: the file exists and every option is one of its `case` labels (or a `[ "$1" = "--x" ]`
     test).
   Placeholders are skipped: [...] and | mark optional and alternative options, words in capitals or
   <...> are values. A program that is not in --bin is a failure when it is in --targets (the
   build's targets: it should have been built) and a note otherwise (a tool being written).
3. Section references. A reference NAME.md "Section" (also NAME.md, "Section" and
   NAME.md ("Section")) in README.md or docs/ names a heading or a bold paragraph lead (**...**) of
   docs/NAME.md that contains Section (case aside). The same references in the code are printed as
   warnings (the code is not this check's to fail).
Exit 0 when everything checks, 1 otherwise, 2 for bad arguments.
"""
import argparse
import re
import shlex
import subprocess
import sys
from pathlib import Path

CODE_DIRS = ("common", "services", "tools", "bench", "scripts")
CODE_EXT = {".cpp", ".hpp", ".h", ".cc", ".sh", ".py", ".js", ".mjs", ".in"}
LOG_TRIGGER = re.compile(
    r"(\b(logs|logged|prints|says|warns)\b[\w\s,'-]{0,30}?|\b(warning|error|stderr|stdout)\b)"
    r"\s*[:(]?\s*(e\.g\.\s*)?$", re.IGNORECASE)
FOREIGN = re.compile(r"Fast DDS|fastdds|DSDP|CVODE|SQLite|podman|docker|gnuplot|CLI11", re.IGNORECASE)
LOG_CHAIN = re.compile(r"^\s*(,|;|and|or|then|, and|, or|, then)\s*$")
QUOTE = re.compile(r"`([^`]+)`|\"([^\"]+)\"")
PLACEHOLDER = re.compile(
    r"\{[^}]*\}|<[^>]*>|\.\.\.|…|(?<![\w.])[-+]?\d+(?:[.,]\d+)*(?![\w])|(?<![\w-])[A-Za-z](?![\w-])"
    r"|(?<![\w-])[A-Z][A-Z0-9_]*(?![\w-])")


def md_files(root):
    files = [root / "README.md"] if (root / "README.md").exists() else []
    return files + sorted((root / "docs").glob("*.md"))


def code_corpus(root):
    texts = {}
    for d in CODE_DIRS:
        for p in (root / d).rglob("*"):
            if p.is_file() and (p.suffix in CODE_EXT or (d == "scripts" and p.suffix == "")) \
                    and "node_modules" not in p.parts:
                try:
                    texts[p] = p.read_text(errors="replace")
                except OSError:
                    pass
    return texts


def blocks(lines):
    """Yields (line number, text, in_code) for every line, code = fenced or indented block."""
    fenced = False
    prev_blank = True
    prev_code = False
    for i, line in enumerate(lines, 1):
        if line.lstrip().startswith("```"):
            fenced = not fenced
            prev_blank, prev_code = False, False
            continue
        indented = line.startswith("    ") and line.strip() != ""
        code = fenced or (indented and (prev_blank or prev_code))
        yield i, line, code
        prev_blank = line.strip() == "" or (not fenced and line.startswith("#"))
        prev_code = code if not prev_blank else prev_code and fenced


def log_quotes(path, lines):
    """(line number, text) of every log text of a Markdown file, by the convention above."""
    out = []
    log_col, in_table = None, False
    for i, line, code in blocks(lines):
        if code:
            continue
        s = line.strip()
        if s.startswith("|"):
            cells = [c.lower() for c in split_cells(s)]
            if not in_table:  # the header row
                in_table = True
                log_col = next((k for k, c in enumerate(cells) if c in ("logs", "log", "message")), None)
                continue
            if log_col is not None and not re.fullmatch(r"[-:| ]+", s):
                cells = split_cells(s)
                if log_col < len(cells):
                    for m in QUOTE.finditer(cells[log_col]):
                        out.append((i, m.group(1) or m.group(2)))
                continue
        else:
            log_col, in_table = None, False
        last_end, last_was_log = 0, False
        for m in QUOTE.finditer(line):
            before = line[last_end:m.start()]
            if last_end == 0 and i >= 2 and not before.strip():
                before = lines[i - 2].strip() + " "  # a quote that opens a line: the line above
            is_log = bool(LOG_TRIGGER.search(before)) or (last_was_log and LOG_CHAIN.match(before))
            context = ((lines[i - 2] if i >= 2 else "") + " " + line[:m.start()])[-160:]
            if is_log and not FOREIGN.search(context):
                out.append((i, m.group(1) or m.group(2)))
            last_end, last_was_log = m.end(), is_log
    return out


def split_cells(row):
    cells, cur, tick = [], "", False
    for ch in row.strip().strip("|"):
        if ch == "`":
            tick = not tick
        if ch == "|" and not tick:
            cells.append(cur.strip())
            cur = ""
        else:
            cur += ch
    cells.append(cur.strip())
    return cells


def fragments(text):
    return [f.strip(" :,;()'") for f in PLACEHOLDER.split(text) if len(f.strip(" :,;()'")) >= 3]


def check_log(text, corpus):
    frags = fragments(text)
    if not frags:
        return True
    return all(any(f in body for body in corpus.values()) for f in frags)


COMMAND_START = re.compile(r"^(build[\w.-]*/bin/[\w.-]+|tsmpc-[\w-]+|tsmpcctl|scripts/[\w./-]+|bench/[\w.-]+\.sh)$")


def commands(lines):
    """(line number, argv) of every command line of our programs in the code blocks."""
    out = []
    entries = list(blocks(lines))
    idx = 0
    while idx < len(entries):
        i, line, code = entries[idx]
        idx += 1
        if not code:
            continue
        text = strip_comment(line.strip())
        # continuation lines: indented and starting with an option or an optional group
        while idx < len(entries) and entries[idx][2] and re.match(r"^\s+[\[-]", entries[idx][1]) \
                and not entries[idx][1].strip().startswith("#"):
            text += " " + strip_comment(entries[idx][1].strip())
            idx += 1
        text = re.sub(r"\$\([^)]*\)", "VALUE", text)
        for part in split_commands(text):
            argv = split_words(part)
            while argv and re.match(r"^[A-Z_][A-Z0-9_]*=", argv[0]):
                argv = argv[1:]
            if argv and argv[0] in ("bash", "sudo"):
                argv = argv[1:]
            if argv and COMMAND_START.match(argv[0]):
                out.append((i, argv))
    return out


def inline_commands(lines):
    """(line number, argv) of backticked command lines in prose: `build*/bin/X ...`, `scripts/X ...`,
    `bench/X.sh ...` or `tsmpc-X word ...` (a program name alone is a name, not a command line)."""
    out = []
    for i, line, code in blocks(lines):
        if code:
            continue
        for m in re.finditer(r"`([^`]+)`", line):
            argv = split_words(re.sub(r"\$\([^)]*\)", "VALUE", m.group(1)))
            while argv and re.match(r"^[A-Z_][A-Z0-9_]*=", argv[0]):
                argv = argv[1:]
            if not argv or not COMMAND_START.match(argv[0]):
                continue
            if argv[0].startswith("tsmpc") and len(argv) < 2:
                continue
            out.append((i, argv))
    return out


def split_commands(text):
    """Splits at "&&", ";" and a spaced "|" outside [...] (inside, "|" separates alternatives)."""
    parts, cur, depth = [], "", 0
    words = text.split(" ")
    for w in words:
        if depth == 0 and w in ("&&", ";", "|"):
            parts.append(cur)
            cur = ""
            continue
        depth += w.count("[") - w.count("]")
        cur += (" " if cur else "") + w
    parts.append(cur)
    return parts


def strip_comment(s):
    m = re.search(r"(^|\s)#", s)
    return s[:m.start()].rstrip() if m else s


def split_words(s):
    try:
        return shlex.split(s)
    except ValueError:
        return s.split()


def option_words(argv):
    """The options used on a command line (alternatives of [a|b] each), without values."""
    opts = []
    for w in argv[1:]:
        for alt in re.split(r"\|", w.strip("[]()")):
            alt = alt.strip("[]()")
            if re.match(r"^--?[A-Za-z]", alt):
                opts.append(alt.split("=", 1)[0])
    return opts


HELP_CACHE = {}


def run_help(exe, chain):
    key = (str(exe), tuple(chain))
    if key not in HELP_CACHE:
        try:
            r = subprocess.run([str(exe), *chain, "--help"], capture_output=True, text=True, timeout=30,
                               stdin=subprocess.DEVNULL)
            HELP_CACHE[key] = (r.returncode, r.stdout + r.stderr)
        except (OSError, subprocess.TimeoutExpired) as e:
            HELP_CACHE[key] = (-1, str(e))
    return HELP_CACHE[key]


def help_options(text):
    return set(re.findall(r"(?<![\w-])(--?[A-Za-z][\w-]*)", text))


def help_subcommands(text):
    subs, on = set(), False
    for line in text.splitlines():
        if re.match(r"^\s*Subcommands:", line, re.IGNORECASE):
            on = True
            continue
        if on:
            m = re.match(r"^\s+([\w-]+)(\s|$)", line)
            if m:
                subs.add(m.group(1))
            elif line.strip() and not line.startswith(" "):
                on = False
    return subs


def is_placeholder(word):
    return bool(re.fullmatch(r"[A-Z][A-Z0-9_]*|<.*>|\.\.\.|VALUE", word))


def check_program(name, argv, bindir, targets, notes):
    exe = bindir / name if bindir else None
    if exe is None or not exe.exists():
        if name in targets:
            return [f"{name}: its target is in this build but {exe} does not exist (build it first)"]
        notes.add(f"note: {name} is not built in this tree (no target); its command lines are not checked")
        return []
    code, text = run_help(exe, [])
    if code != 0:
        return [f"{name} --help exited {code}: {text.strip()[:200]}"]
    allowed = help_options(text)
    chain = []
    subs = help_subcommands(text)
    depth, first, after_option = 0, True, False
    for w in argv[1:]:
        inside = depth > 0 or w.startswith("[")
        depth += w.count("[") - w.count("]")
        if inside:
            after_option = False
            continue
        if w.startswith("-"):
            after_option = True
            continue
        if not subs:
            break
        if w in subs:
            chain.append(w)
            code, text = run_help(exe, chain)
            if code != 0:
                return [f"{name} {' '.join(chain)} --help exited {code}: {text.strip()[:200]}"]
            allowed |= help_options(text)
            subs = help_subcommands(text)
            first, after_option = True, False
            continue
        if first and not after_option and not is_placeholder(w):
            return [f"{name}: '{w}' is not a subcommand of '{' '.join([name, *chain])}' (it has: {', '.join(sorted(subs))})"]
        first, after_option = False, False
    bad = [o for o in option_words(argv) if o not in allowed]
    return [f"{' '.join([name, *chain])}: option {o} is not in its --help" for o in dict.fromkeys(bad)]


def check_bench(name, argv, root):
    src = root / "bench" / f"{name}.cpp"
    if not src.exists():
        return [f"{name}: neither a tsmpc program nor a benchmark (bench/{name}.cpp)"]
    allowed = set(re.findall(r"\"(--?[A-Za-z][\w-]*)\"", src.read_text(errors="replace")))
    bad = [o for o in option_words(argv) if o not in allowed]
    return [f"{name}: option {o} is not an option of bench/{name}.cpp" for o in dict.fromkeys(bad)]


def check_script(path, argv, root):
    p = root / path
    if not p.is_file():
        return [f"{path}: no such script"]
    text = p.read_text(errors="replace")
    allowed = set()
    for m in re.finditer(r"((?:--?[A-Za-z][\w-]*\|)*--?[A-Za-z][\w-]*)\)", text):
        allowed |= set(m.group(1).split("|"))
    allowed |= set(re.findall(r"==?\s*[\"']?(--?[A-Za-z][\w-]*)[\"']?\s*\]", text))  # [ "$1" = "--x" ]
    bad = [o for o in option_words(argv) if o not in allowed]
    return [f"{path}: option {o} is not one of its case labels" for o in dict.fromkeys(bad)]


SECTION_REF = re.compile(r"([\w-]+\.md),? \(?\"([^\"]+)\"")


def has_section(target, section):
    """Whether a heading or a bold paragraph lead (**...**) of the file contains section."""
    if not target.exists():
        return False
    text = target.read_text(errors="replace")
    anchors = [h.lstrip("#").strip() for h in text.splitlines() if h.startswith("#")]
    anchors += re.findall(r"^\s*(?:[-*]\s+|\d+\.\s+)?\*\*([^*]+)\*\*", text, re.MULTILINE)
    return any(section.lower() in a.lower() for a in anchors)


def section_refs(root, lines):
    """(line number, file, section, ok) of every section reference of a Markdown file."""
    out = []
    for i, line, code in blocks(lines):
        if code:
            continue
        for m in SECTION_REF.finditer(line):
            target = root / "docs" / m.group(1)
            if not target.exists():
                out.append((i, m.group(1), m.group(2), False))
                continue
            out.append((i, m.group(1), m.group(2), has_section(target, m.group(2))))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", default=str(Path(__file__).resolve().parent.parent))
    ap.add_argument("--bin", default="", help="the build's bin directory (our programs' --help)")
    ap.add_argument("--targets", default="", help="programs that are targets of this build, separated by , or ;")
    ap.add_argument("-v", "--verbose", action="store_true")
    a = ap.parse_args()
    root = Path(a.root)
    bindir = Path(a.bin) if a.bin else None
    if bindir is not None and not bindir.is_dir():
        print(f"check-docs: --bin {bindir} is not a directory", file=sys.stderr)
        return 2
    targets = set(t for t in re.split(r"[,;]", a.targets) if t)
    corpus = code_corpus(root)
    failures, notes = [], set()
    n_logs = n_cmds = 0
    for md in md_files(root):
        rel = md.relative_to(root)
        lines = md.read_text(errors="replace").splitlines()
        for i, text in log_quotes(md, lines):
            n_logs += 1
            ok = check_log(text, corpus)
            if a.verbose:
                print(f"{rel}:{i}: log text {'ok' if ok else 'MISSING'}: {text}")
            if not ok:
                failures.append(f"{rel}:{i}: log text not found in the code: \"{text}\" "
                                f"(fragments {fragments(text)})")
        for i, f, section, ok in section_refs(root, lines):
            if a.verbose:
                print(f"{rel}:{i}: section {'ok' if ok else 'MISSING'}: {f} \"{section}\"")
            if not ok:
                failures.append(f"{rel}:{i}: docs/{f} has no heading or bold lead \"{section}\"")
        for i, argv in commands(lines) + inline_commands(lines):
            n_cmds += 1
            word = argv[0]
            m = re.match(r"^build[\w.-]*/bin/([\w.-]+)$", word)
            name = m.group(1) if m else word
            if word.startswith("scripts/") or word.startswith("bench/"):
                errs = check_script(word, argv, root)
            elif name.startswith("tsmpc"):
                errs = check_program(name, argv, bindir, targets, notes)
            else:
                errs = check_bench(name, argv, root)
            if a.verbose:
                print(f"{rel}:{i}: command {'ok' if not errs else 'BAD'}: {' '.join(argv)}")
            failures += [f"{rel}:{i}: {e}  [{' '.join(argv)}]" for e in errs]
    for path, body in sorted(corpus.items()):  # the code's references to a docs section: warnings
        if path.name == "check-docs.py":
            continue
        for ln, line in enumerate(body.splitlines(), 1):
            for m in re.finditer(r"docs/([\w-]+\.md),? \(?\"([^\"]+)\"", line):
                if not has_section(root / "docs" / m.group(1), m.group(2)):
                    notes.add(f"warning: {path.relative_to(root)}:{ln}: docs/{m.group(1)} has no heading "
                              f"or bold lead \"{m.group(2)}\"")
    for n in sorted(notes):
        print(n)
    for f in failures:
        print(f)
    print(f"check-docs: {n_logs} log texts, {n_cmds} command lines, {len(failures)} failures")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
