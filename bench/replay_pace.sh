#!/usr/bin/env bash
# Pace accuracy of tsmpc-replay on this machine: an in-process run of each scenario
# (tsmpc-analyze simulate) replayed at each rate R with nobody reading, and the replay's own
# measurement per pass: achieved rate (recorded time over wall time, first to last sample)
# against R, and each sample's lateness behind its due time (median, p99, max). Writes
# replay_pace.md (a table) into --out, with the load average next to it.
#   bench/replay_pace.sh [--rates "1 2 10 50"] [--scenarios "paper-step paper-step-1ms"]
#                        [--out DIR] [--bin DIR] [--domain N]
# A benchmark, never a test: the machine is shared, so read the numbers next to the load shown.
set -euo pipefail

rates="1 2 10 50"
scenarios="paper-step paper-step-4ms paper-step-1ms"
root="$(cd "$(dirname "$0")/.." && pwd)"
out="$root/runs/replay-pace"
bin="$root/build/bin"
domain=72
while [ $# -gt 0 ]; do
  case "$1" in
    --rates) rates="${2:?}"; shift 2 ;;
    --scenarios) scenarios="${2:?}"; shift 2 ;;
    --out) out="${2:?}"; shift 2 ;;
    --bin) bin="${2:?}"; shift 2 ;;
    --domain) domain="${2:?}"; shift 2 ;;
    *) echo "replay_pace: unknown option '$1'" >&2; exit 2 ;;
  esac
done
mkdir -p "$out"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT

table="$out/replay_pace.md"
{
  echo "| scenario | samples/s recorded | R | recorded s | wall s | achieved rate | error % | lateness median ms | p99 ms | max ms | load avg |"
  echo "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
} > "$table"
for sc in $scenarios; do
  db="$tmp/$sc.db"
  "$bin/tsmpc-analyze" simulate "$root/deploy/config/$sc.yaml" --db "$db" --run "$sc" >/dev/null 2>&1
  for r in $rates; do
    echo "replay_pace: $sc at R = $r" >&2
    line="$("$bin/tsmpc-replay" "$db" --rate "$r" --domain "$domain" 2>/dev/null | grep '^pass 1')"
    load="$(cut -d' ' -f1 /proc/loadavg)"
    # pass 1 (ID): N samples, A s recorded in B s: achieved rate C (target R, E %), lateness median M ms, p99 P ms, max X ms
    echo "$line" | sed -E "s/^pass 1 \([^)]*\): ([0-9]+) samples, ([0-9.]+) s recorded in ([0-9.]+) s: achieved rate ([0-9.]+) \(target [0-9.e+]+, ([-+0-9.]+) %\), lateness median ([-0-9.]+) ms, p99 ([-0-9.]+) ms, max ([-0-9.]+) ms.*/\1 \2 \3 \4 \5 \6 \7 \8/" |
      while read -r n rec wall ach err med p99 max; do
        rate_s=$(awk -v n="$n" -v s="$rec" 'BEGIN { printf "%.0f", (s > 0 ? n / s : 0) }')
        echo "| $sc | $rate_s | $r | $rec | $wall | $ach | $err | $med | $p99 | $max | $load |" >> "$table"
      done
  done
done
cat "$table"
