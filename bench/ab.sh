#!/usr/bin/env bash
# Interleaved A/B of dds_bench between two builds on this machine, same sitting: A B A B ...
# (pairs), each a dds_bench of --runs unobserved lockstep runs. Prints, per build, the median over
# all its runs of steps/s and of CPU us and context switches per step (all 8 processes), and the
# ratios B/A. The machine is shared and noisy: interleaving spreads the noise over both builds.
# With --period S (realtime; --system a scenario whose Ts is S) it also prints, per build, the
# missed periods of every run (observed ones included) and the observed sensor-to-actuator
# median, p90 and p99 (medians over the pairs), and writes steal.csv (build, missed %, steal % per
# run) and missed-vs-steal.png (gnuplot) next to the raw outputs: on a VM the misses follow the
# hypervisor's steal time (docs/performance.md).
#
#   bench/ab.sh A_BIN_DIR B_BIN_DIR [--pairs N (4)] [--runs N (3)] [--steps N (3000)] [--domain D (77)]
#               [--period S --system FILE]
set -euo pipefail
a=${1:?A_BIN_DIR}; b=${2:?B_BIN_DIR}; shift 2
pairs=4 runs=3 steps=3000 domain=77
extra=()
while [ $# -gt 0 ]; do
  case "$1" in
    --pairs) pairs=$2; shift 2 ;; --runs) runs=$2; shift 2 ;;
    --steps) steps=$2; shift 2 ;; --domain) domain=$2; shift 2 ;;
    --period|--system) extra+=("$1" "$2"); shift 2 ;;
    *) echo "ab.sh: unknown argument '$1'" >&2; exit 2 ;;
  esac
done
for d in "$a" "$b"; do [ -x "$d/dds_bench" ] || { echo "ab.sh: no dds_bench in $d" >&2; exit 2; }; done
out=$(mktemp -d /tmp/tsmpc-ab.XXXXXX)
for p in $(seq 1 "$pairs"); do
  for side in A B; do
    dir=$a; [ $side = B ] && dir=$b
    "$dir/dds_bench" --runs "$runs" --steps "$steps" --domain "$domain" "${extra[@]}" > "$out/$side-$p.txt" 2>&1 ||
      { echo "ab.sh: dds_bench of $side failed (pair $p), see $out/$side-$p.txt" >&2; exit 1; }
    echo "ab.sh: pair $p/$pairs $side done" >&2
  done
done
python3 - "$out" "$pairs" <<'PY'
import re, statistics, sys, glob
out, pairs = sys.argv[1], int(sys.argv[2])
def parse(f):
    t = open(f).read()
    m = re.search(r"not observed: median of \d+ runs \(min, max\), plant's report \| (\d+) \((\d+), (\d+)\)", t)
    cpu = re.search(r"\*\*all \d+ processes\*\* \| \*\*(\d+)\*\* \| \*\*([\d.]+)\*\*", t)
    return (int(m.group(1)) if m else None, int(cpu.group(1)) if cpu else None, float(cpu.group(2)) if cpu else None)
res = {s: [parse(f"{out}/{s}-{p}.txt") for p in range(1, pairs + 1)] for s in "AB"}
med = {s: [statistics.median([r[i] for r in res[s] if r[i] is not None]) for i in range(3)] for s in "AB"}
print("| build | steps/s (median of pairs' medians) | CPU us/step | ctx switches/step | per pair steps/s |")
print("|---|---:|---:|---:|---|")
for s in "AB":
    print(f"| {s} | {med[s][0]:.0f} | {med[s][1]:.0f} | {med[s][2]:.1f} | {', '.join(str(r[0]) for r in res[s])} |")
print(f"| B/A | {med['B'][0]/med['A'][0]:.3f} | {med['B'][1]/med['A'][1]:.3f} | {med['B'][2]/med['A'][2]:.3f} | |")
def realtime(f):
    t = open(f).read()
    missed = [(int(a), int(b)) for a, b in re.findall(r"realtime, .*?: missed (\d+) of (\d+) periods", t)]
    steal = [float(x) for x in re.findall(r"; steal ([\d.]+) %", t)]
    s2a = re.search(r"\| sensor-to-actuator: [^|]*\| \d+ \| ([\d.]+) \| ([\d.]+) \| ([\d.]+) \|", t)
    return missed, [float(x) for x in s2a.groups()] if s2a else None, steal
rt = {s: [realtime(f"{out}/{s}-{p}.txt") for p in range(1, pairs + 1)] for s in "AB"}
if any(r[0] for s in "AB" for r in rt[s]):
    print()
    print("| build | missed periods (all runs) | missed % | steal % (all runs) | observed sensor-to-actuator median / p90 / p99 us |")
    print("|---|---|---:|---|---|")
    for s in "AB":
        ms = [m for p in rt[s] for m in p[0]]
        tot, n = sum(a for a, _ in ms), sum(b for _, b in ms)
        s2a = [p[1] for p in rt[s] if p[1]]
        q = [statistics.median(x[i] for x in s2a) for i in range(3)] if s2a else [float("nan")] * 3
        st = ', '.join(f"{x:.1f}" for p in rt[s] for x in p[2])
        print(f"| {s} | {', '.join(str(a) for a, _ in ms)} | {100 * tot / n:.3f} | {st} | {q[0]:.0f} / {q[1]:.0f} / {q[2]:.0f} |")
    with open(f"{out}/steal.csv", "w") as csv:
        csv.write("build,missed_pct,steal_pct\n")
        for s in "AB":
            for p in rt[s]:
                for (a, b), st in zip(p[0], p[2]):
                    csv.write(f"{s},{100 * a / b:.4f},{st:.3f}\n")
print(f"(raw outputs: {out})")
PY
if [ -f "$out/steal.csv" ] && command -v gnuplot > /dev/null; then
  gnuplot <<GP
set terminal pngcairo size 800,500
set output "$out/missed-vs-steal.png"
set datafile separator ","
set key top left
set xlabel "steal time over the run, % of the CPUs (/proc/stat)"
set ylabel "missed periods, %"
set grid
plot "< grep '^A,' $out/steal.csv" using 3:2 with points pt 7 ps 1.2 title "A", \\
     "< grep '^B,' $out/steal.csv" using 3:2 with points pt 5 ps 1.2 title "B"
GP
  echo "ab.sh: plot $out/missed-vs-steal.png" >&2
fi
