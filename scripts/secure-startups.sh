#!/usr/bin/env bash
# Secure start-up reliability: the documented secure launch, N times in a row.
#   scripts/secure-startups.sh N [--limit S (15)] [--bin DIR] [--material DIR] [--logs DIR] [--keep-logs]
# Each launch: `TSMPC_SECURITY_DIR=DIR tsmpc-launch up` (deploy/compose.yaml, default profile),
# on its own DDS domain (claimed like the tests' domains, /tmp/tsmpc-test-domains) and its own
# database, killed after --limit seconds. A launch is completed when the launcher exits 0 within
# the limit and the database holds one complete run of 100 plant states and 100 commands.
# Start-up = launch to the blender's first blended step (its "step 0:" log line). Prints one line
# per launch, then "K of N launches completed; start-up median / p99 / max S / S / S s", and how
# often the services serialised Fast DDS 2.9.1's racy builtin matching (docs/security.md).
# Logs of failed launches are kept in --logs (default: a new /tmp directory). Not a unit test.
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
[[ $# -ge 1 && $1 =~ ^[0-9]+$ ]] || { sed -n 2,11p "$0" >&2; exit 2; }
n=$1; shift
limit=15 bin="" material="" logs="" keep=0
while [[ $# -gt 0 ]]; do
  case $1 in
    --limit) limit=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --material) material=$2; shift 2 ;;
    --logs) logs=$2; shift 2 ;;
    --keep-logs) keep=1; shift ;;
    -h|--help) sed -n 2,11p "$0"; exit 0 ;;
    *) echo "secure-startups: unknown option $1" >&2; exit 2 ;;
  esac
done
[[ -n $bin ]] || bin="$here/build/bin"
[[ -x $bin/tsmpc-launch && -x $bin/tsmpc-plant ]] || { echo "secure-startups: no binaries in $bin (build first)" >&2; exit 2; }
[[ -n $logs ]] || logs=$(mktemp -d /tmp/tsmpc-secure-startups.XXXXXX)
mkdir -p "$logs"
if [[ -z $material ]]; then
  material="$logs/material"
  "$here/deploy/security/init.sh" "$material" >/dev/null 2>&1
fi

# A domain of our own, claimed as tests/integration/process.cpp domain_for() does (a file holding
# our pid; a file whose pid is gone is stale), so tests and other runs never share it.
claims=/tmp/tsmpc-test-domains
mkdir -p "$claims"
domain=""
release() { [[ -n $domain ]] && rm -f "$claims/$domain"; domain=""; }
claim() {
  local id owner
  for id in $(seq 100 230 | shuf); do
    if (set -o noclobber; echo "$$ secure-startups" >"$claims/$id") 2>/dev/null; then domain=$id; return 0; fi
    owner=$(cat "$claims/$id" 2>/dev/null || true)
    if [[ -n ${owner%% *} ]] && ! kill -0 "${owner%% *}" 2>/dev/null; then
      rm -f "$claims/$id"
      if (set -o noclobber; echo "$$ secure-startups" >"$claims/$id") 2>/dev/null; then domain=$id; return 0; fi
    fi
  done
  echo "secure-startups: no free domain in 100..230" >&2; exit 1
}
# The domain's shared-memory port files nobody holds (a killed launch leaves them; a locked port
# mutex left behind makes the next participant on that port wait).
clean_domain_shm() {
  local first=$((7400 + 250 * $1)) p f
  for ((p = first; p < first + 250; ++p)); do
    for f in /dev/shm/fastrtps_port$p /dev/shm/sem.fastrtps_port${p}_mutex; do
      [[ -e $f ]] && ! fuser -s "$f" 2>/dev/null && rm -f "$f"
    done
  done
  return 0
}
trap 'release' EXIT

ok=0 serialised=0
times=()
for ((i = 1; i <= n; ++i)); do
  claim
  db="$logs/run-$i.db" log="$logs/launch-$i.log"
  rm -f "$db"
  t0=$(date +%s.%N)
  rc=0
  TSMPC_SECURITY_DIR="$material" TSMPC_DOMAIN=$domain TSMPC_DB="$db" \
    timeout -s TERM -k 10 "$limit" "$bin/tsmpc-launch" up --bin-dir "$bin" -f "$here/deploy/compose.yaml" \
    >"$log" 2>&1 || rc=$?
  t1=$(date +%s.%N)
  clean_domain_shm "$domain"
  used=$domain
  release
  plain=$(sed 's/\x1b\[[0-9;]*m//g' "$log")
  states=$(sqlite3 "$db" "select count(*) from plant_state" 2>/dev/null || echo 0)
  cmds=$(sqlite3 "$db" "select count(*) from command" 2>/dev/null || echo 0)
  complete=$(sqlite3 "$db" "select count(*) from runs where complete = 1" 2>/dev/null || echo 0)
  # The blender's first blended step, as an absolute time (log timestamps are UTC).
  first=$(grep -m1 -oE '^blender +\| [0-9T:.-]+ \[blender\] info step 0:' <<<"$plain" | grep -oE '[0-9]{4}-[0-9-]+T[0-9:.]+' || true)
  startup=""
  [[ -n $first ]] && startup=$(awk -v a="$(date -u -d "${first/T/ }" +%s.%N)" -v b="$t0" 'BEGIN { printf "%.2f", a - b }')
  ser=$(grep -cE 'tsmpc dds security: serialised concurrent' <<<"$plain" || true)
  serialised=$((serialised + ser))
  wall=$(awk -v a="$t1" -v b="$t0" 'BEGIN { printf "%.2f", a - b }')
  if [[ $rc -eq 0 && $states -eq 100 && $cmds -eq 100 && $complete -eq 1 && -n $startup ]]; then
    ok=$((ok + 1))
    times+=("$startup")
    echo "launch $i: completed, domain $used, start-up $startup s, total $wall s, serialised matches $ser"
    [[ $keep -eq 1 ]] || rm -f "$log" "$db"
  else
    echo "launch $i: FAILED (launcher rc $rc, $states states, $cmds commands, complete $complete, total $wall s), log $log"
    # Which services never reached the run, and what Fast DDS said most (distinct message, count).
    grep -oE '^[a-z0-9-]+ +\| .*\[(SECURITY[A-Z_]*|RTPS_[A-Z_]*) (Warning|Error)\] [^\-]*' <<<"$plain" |
      sed -E 's/\| [0-9-]+ [0-9:.]+ /| /' | sort | uniq -c | sort -rn | head -8 | sed 's/^/    /'
  fi
  rm -f "$db-journal" "$db-wal" "$db-shm"
done

stats=$(printf '%s\n' "${times[@]:-}" | sort -n | awk 'NF { v[++n] = $1 } END {
  if (n == 0) { print "- / - / -"; exit }
  med = (n % 2) ? v[(n + 1) / 2] : (v[n / 2] + v[n / 2 + 1]) / 2
  p = int(0.99 * n + 0.999999); if (p < 1) p = 1; if (p > n) p = n
  printf "%.2f / %.2f / %.2f", med, v[p], v[n] }')
echo "$ok of $n launches completed; start-up median / p99 / max $stats s"
echo "concurrent Fast DDS matches serialised (calls Fast DDS 2.9.1 would have run concurrently on shared data, docs/security.md): $serialised"
echo "logs: $logs"
[[ $ok -eq $n ]]
