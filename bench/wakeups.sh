#!/usr/bin/env bash
# Who wakes whom, and why: records every scheduler wake-up on the machine for a few seconds
# (perf, sched:sched_wakeup with DWARF call stacks) while the tsmpc processes run, then counts
# them by (waking process, woken process, reason). The reason is the first Fast DDS frame above
# the wake: a shared-memory delivery (SharedMemTransport::push_discard), a timer re-armed on the
# participant's event thread (ResourceEvent::notify, named by its caller: liveliness,
# nack suppression, heartbeat response...), else the first frames of the waker's stack.
# On this 2-core paravirtualised VM every sleep/wake-up is expensive, so this table is where the
# cost of a QoS setting shows (docs/performance.md, "Event-thread wake-ups and heartbeats").
#
#   bench/wakeups.sh [--seconds S (1)] [--match PREFIX (tsmpc)] [--top N (30)]
# Start the system first (e.g. build/bin/dds_bench --steps 20000 --runs 1 &), then this.
# Needs perf (Debian: linux-perf) and root or kernel.perf_event_paranoid <= 1. Not a test.
set -euo pipefail
seconds=1 match=tsmpc top=30
while [[ $# -gt 0 ]]; do
  case $1 in
    --seconds) seconds=$2; shift 2 ;;
    --match) match=$2; shift 2 ;;
    --top) top=$2; shift 2 ;;
    -h|--help) sed -n 2,14p "$0"; exit 0 ;;
    *) echo "wakeups: unknown option $1" >&2; exit 2 ;;
  esac
done
command -v perf >/dev/null || { echo "wakeups: perf not found (apt-get install linux-perf)" >&2; exit 2; }
work=$(mktemp -d /tmp/tsmpc-wakeups.XXXXXX)
trap 'rm -rf "$work"' EXIT
perf record -q -e sched:sched_wakeup --call-graph dwarf,16384 -a -o "$work/perf.data" -- sleep "$seconds" >/dev/null 2>&1 ||
  { echo "wakeups: perf record failed (permissions? perf_event_paranoid)" >&2; exit 1; }
perf script -i "$work/perf.data" -F comm,tid,ip,sym,dso,trace 2>/dev/null >"$work/script.txt"
python3 - "$work/script.txt" "$match" "$top" "$seconds" <<'PY'
import collections, re, sys
path, match, top, seconds = sys.argv[1], sys.argv[2], int(sys.argv[3]), float(sys.argv[4])
counts, total = collections.Counter(), 0
for block in open(path, errors="replace").read().split("\n\n"):
    lines = [l for l in block.strip().split("\n") if l.strip()]
    if not lines:
        continue
    waker = lines[0].split()[0]
    woken = lines[0].split("comm=")[1].split()[0] if "comm=" in lines[0] else "?"
    if not (waker.startswith(match) and woken.startswith(match)):
        continue
    frames = []
    for l in lines[1:]:
        if "kernel.kallsyms" in l or "libc.so" in l:
            continue
        parts = l.strip().split(None, 1)
        if len(parts) < 2 or "unknown" in parts[1]:
            continue
        name = re.sub(r"\+0x[0-9a-f]+", "", parts[1])
        for ns in ("eprosima::fastrtps::rtps::", "eprosima::fastdds::rtps::", "eprosima::fastdds::"):
            name = name.replace(ns, "")
        frames.append(name.split("(")[0].strip()[:48])
    chain = " < ".join(frames)
    if "push_discard" in chain:
        why = "shared-memory delivery"
    elif "ResourceEvent::notify" in chain:
        i = next(k for k, f in enumerate(frames) if f.startswith("ResourceEvent::notify"))
        why = "event-thread timer: " + " < ".join(frames[i + 1:i + 3])
    else:
        why = " < ".join(frames[:3]) or "?"
    counts[(waker, woken, why)] += 1
    total += 1
print(f"{total} wake-ups between '{match}*' threads in {seconds:g} s ({total / seconds:.0f}/s)")
print(f"{'count':>7}  {'waker':<16} {'woken':<16} reason")
for (waker, woken, why), n in counts.most_common(top):
    print(f"{n:>7}  {waker:<16} {woken:<16} {why}")
PY
