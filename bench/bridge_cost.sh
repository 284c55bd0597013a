#!/usr/bin/env bash
# The bridge's cost (docs/performance.md, "The bridge"): bench/dds_bench interleaved without and
# with tsmpc-bridge plus one connected Foxglove client (tests/bridge/foxglove_client.js, subscribed
# to every channel before the run), PAIRS pairs of single dds_bench runs on one domain.
#   bench/bridge_cost.sh [--build DIR] [--pairs N] [--steps N] [--period S --system FILE] [--client run|decode|count]
#                        [--client-nice N]
# --client run (default): the client decodes every sample's CDR (@foxglove/omgidl-serialization)
# and keeps every decoded sample (a recording); decode: it decodes every sample and keeps the
# newest per channel (a plotting viewer); count: it only counts them (no decoding). --client-nice:
# the client's nice value (0: the loop's own priority, as a viewer started by hand has).
# Prints per run the plant's steps/s, the 8 processes' CPU per step (dds_bench's own table), the
# bridge's CPU per step (/proc between before and after dds_bench, over the 2 x STEPS states
# dds_bench's two runs publish) and, realtime, dds_bench's missed periods; then the medians and
# ratios. The client (node) is not counted in the system's CPU: it stands for a viewer, not for
# the system; its own CPU per step is printed beside (it shares the 2 vCPUs with the loop).
# Needs `bash scripts/install-deps.sh --test-tools` (node and tests/node's packages).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
build=$root/build pairs=5 steps=3000 period= system= client=run client_nice=0
while [[ $# -gt 0 ]]; do
  case $1 in
    --build) build=$2; shift 2 ;;
    --pairs) pairs=$2; shift 2 ;;
    --steps) steps=$2; shift 2 ;;
    --period) period=$2; shift 2 ;;
    --system) system=$2; shift 2 ;;
    --client) client=$2; shift 2 ;;
    --client-nice) client_nice=$2; shift 2 ;;
    *) echo "usage: $0 [--build DIR] [--pairs N] [--steps N] [--period S --system FILE] [--client run|decode|count] [--client-nice N]" >&2; exit 2 ;;
  esac
done
case $client in run | decode | count) ;; *) echo "$0: --client $client: run, decode or count" >&2; exit 2 ;; esac
bin=$build/bin
domain=231 port=18765
for p in dds_bench tsmpc-bridge; do [[ -x $bin/$p ]] || { echo "$0: $bin/$p not built" >&2; exit 1; }; done
command -v node >/dev/null || { echo "$0: node not found (scripts/install-deps.sh --test-tools)" >&2; exit 1; }
work=$(mktemp -d /tmp/tsmpc-bridge-cost-XXXXXX)
bridge_pid= client_pid=
cleanup() {
  [[ -n $client_pid ]] && kill "$client_pid" 2>/dev/null && wait "$client_pid" 2>/dev/null || true
  [[ -n $bridge_pid ]] && kill "$bridge_pid" 2>/dev/null && wait "$bridge_pid" 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT
extra=(--steps "$steps" --runs 1 --domain $domain)
mode=lockstep
if [[ -n $period ]]; then extra+=(--period "$period" --system "${system:?--period needs --system}"); mode=realtime; fi
[[ -n $system && -z $period ]] && extra+=(--system "$system")

cpu_ticks() { awk '{print $14 + $15}' "/proc/$1/stat"; }
run_bench() {  # run_bench TAG -> "steps_s cpu_us_8 missed_line"
  local out=$work/$1.txt
  "$bin/dds_bench" "${extra[@]}" >"$out" 2>&1 || { echo "dds_bench failed ($1):" >&2; tail -20 "$out" >&2; exit 1; }
  local sps cpu miss
  sps=$(grep -m1 'loop processes, not observed: median' "$out" | awk -F'|' '{print $3}' | awk '{print $1}')
  cpu=$(grep -m1 -E 'all [0-9]+ processes' "$out" | awk -F'|' '{print $3}' | tr -d '* ')
  miss=$(grep -m1 '^realtime, unobserved' "$out" | sed 's/^realtime, unobserved-1: //' || true)
  echo "$sps $cpu ${miss:--}"
}
hz=$(getconf CLK_TCK)
printf '| pair | run | steps/s | CPU us/step (8 processes) | bridge CPU us/step | client CPU us/step | misses (realtime) |\n|---|---|---|---|---|---|---|\n'
declare -a a_sps b_sps a_cpu b_cpu b_br b_cl
for ((i = 1; i <= pairs; i++)); do
  read -r s c m < <(run_bench "a$i")
  printf '| %d | no bridge | %s | %s | - | - | %s |\n' "$i" "$s" "$c" "$m"
  a_sps+=("$s"); a_cpu+=("$c")
  "$bin/tsmpc-bridge" --domain $domain --mode $mode ${period:+--period $period} --port $port --exit-on-stop false \
      --log-level warn >"$work/bridge$i.out" 2>"$work/bridge$i.err" &
  bridge_pid=$!
  until grep -q 'listening on' "$work/bridge$i.out"; do
    kill -0 $bridge_pid 2>/dev/null || { echo "bridge exited:" >&2; cat "$work/bridge$i.err" >&2; exit 1; }
    sleep 0.1
  done
  NODE_PATH=$root/tests/node/node_modules nice -n "$client_nice" node "$root/tests/bridge/foxglove_client.js" "$client" "ws://127.0.0.1:$port" \
      "$work/client$i.json" >"$work/client$i.out" 2>"$work/client$i.err" &
  client_pid=$!
  until grep -q '^subscribed' "$work/client$i.out"; do
    kill -0 $client_pid 2>/dev/null || { echo "client exited:" >&2; cat "$work/client$i.err" >&2; exit 1; }
    sleep 0.1
  done
  t0=$(cpu_ticks $bridge_pid) c0=$(cpu_ticks $client_pid)
  read -r s c m < <(run_bench "b$i")
  t1=$(cpu_ticks $bridge_pid) c1=$(cpu_ticks $client_pid)
  br=$(awk -v d=$((t1 - t0)) -v hz="$hz" -v n="$steps" 'BEGIN { printf "%.0f", d / hz * 1e6 / (2 * n) }')
  cl=$(awk -v d=$((c1 - c0)) -v hz="$hz" -v n="$steps" 'BEGIN { printf "%.0f", d / hz * 1e6 / (2 * n) }')
  printf '| %d | bridge + client | %s | %s | %s | %s | %s |\n' "$i" "$s" "$c" "$br" "$cl" "$m"
  b_sps+=("$s"); b_cpu+=("$c"); b_br+=("$br"); b_cl+=("$cl")
  grep -h 'dropped\|lost' "$work/bridge$i.err" | tail -3 || true
  kill $client_pid; wait $client_pid 2>/dev/null || true; client_pid=
  kill $bridge_pid; wait $bridge_pid 2>/dev/null || true; bridge_pid=
done
median() { printf '%s\n' "$@" | sort -g | awk '{v[NR] = $1} END { print (NR % 2) ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2 }'; }
ms=$(median "${a_sps[@]}") mb=$(median "${b_sps[@]}") ca=$(median "${a_cpu[@]}") cb=$(median "${b_cpu[@]}") cbr=$(median "${b_br[@]}") ccl=$(median "${b_cl[@]}")
echo
echo "medians of $pairs pairs ($mode, $steps steps, client $client at nice $client_nice): steps/s $ms without, $mb with the bridge and a client" \
     "($(awk -v a="$ms" -v b="$mb" 'BEGIN { printf "%+.1f %%", 100 * (b / a - 1) }'));" \
     "CPU per step (8 processes) $ca us without, $cb us with, + the bridge's $cbr us:" \
     "$(awk -v a="$ca" -v b="$cb" -v c="$cbr" 'BEGIN { printf "%+.1f %% in all (%+.1f %% of the 8 processes alone)", 100 * ((b + c) / a - 1), 100 * (b / a - 1) }');" \
     "the client's own $ccl us per step"
# Each pair's own ratio (with / without), then their median: the host's slow spells, which last
# longer than a pair, weigh on both runs of a pair alike.
declare -a r_sps r_cpu
for ((i = 0; i < pairs; i++)); do
  r_sps+=("$(awk -v a="${a_sps[i]}" -v b="${b_sps[i]}" 'BEGIN { print b / a }')")
  r_cpu+=("$(awk -v a="${a_cpu[i]}" -v b="${b_cpu[i]}" -v c="${b_br[i]}" 'BEGIN { print (b + c) / a }')")
done
echo "median of the pairs' ratios: steps/s $(awk -v r="$(median "${r_sps[@]}")" 'BEGIN { printf "%+.1f %%", 100 * (r - 1) }')," \
     "CPU per step in all $(awk -v r="$(median "${r_cpu[@]}")" 'BEGIN { printf "%+.1f %%", 100 * (r - 1) }')"
