#!/usr/bin/env bash
# Delay, jitter, loss and reordering on the UDP traffic of one network namespace's interface,
# both directions, by tsmpc-impair reading an NFQUEUE there.
#   scripts/impair.sh apply  --netns NS [--dev IF (eth0)] [--queue N (0)] [--direction both|egress|ingress]
#                            [--delay-ms D] [--jitter F] [--jitter-dist uniform|normal] [--loss PCT]
#                            [--seed S] [--fifo] [--rt-priority P]
#   scripts/impair.sh lift   --netns NS     (prints what tsmpc-impair did; nothing to lift is fine)
#     stdout is only tsmpc-impair's "name value" lines; diagnostics go to stderr.
#   scripts/impair.sh status --netns NS
# apply replaces an impairment already applied in NS. The rules are iptables-nft NFQUEUE rules in
# chains of their own (mangle TSMPC_IMPAIR_OUT / TSMPC_IMPAIR_IN, jumped to from OUTPUT / INPUT for
# IF): this kernel has no netem and no nft `queue` expression, but the xtables NFQUEUE target.
# With --queue-bypass a packet passes unimpaired when no reader holds the queue. Needs root.
# tsmpc-impair: $TSMPC_IMPAIR, else build/bin/tsmpc-impair of this checkout, else on PATH.
# State: /run/tsmpc-impair/NS/ (pid, log, stats).
set -euo pipefail
here="$(cd "$(dirname "$0")/.." && pwd)"
verb=${1:-}
[[ $verb == apply || $verb == lift || $verb == status ]] || { sed -n 2,15p "$0" >&2; exit 2; }
shift
netns="" dev=eth0 queue=0 direction=both tool_args=()
while [[ $# -gt 0 ]]; do
  case $1 in
    --netns) netns=$2; shift 2 ;;
    --dev) dev=$2; shift 2 ;;
    --queue) queue=$2; shift 2 ;;
    --direction) direction=$2; shift 2 ;;
    --delay-ms|--jitter|--jitter-dist|--loss|--seed|--rt-priority) tool_args+=("$1" "$2"); shift 2 ;;
    --fifo) tool_args+=("$1"); shift ;;
    *) echo "impair: unknown option '$1'" >&2; exit 2 ;;
  esac
done
[[ -n $netns ]] || { echo "impair: --netns is required" >&2; exit 2; }
[[ -e /run/netns/$netns ]] || { echo "impair: --netns '$netns': no such network namespace" >&2; exit 1; }
[[ $direction == both || $direction == egress || $direction == ingress ]] \
  || { echo "impair: --direction '$direction' is not both, egress or ingress" >&2; exit 2; }
[[ $queue =~ ^[0-9]+$ && $queue -le 65535 ]] || { echo "impair: --queue '$queue' is not in 0..65535" >&2; exit 2; }
[[ $(id -u) -eq 0 ]] || { echo "impair: needs root" >&2; exit 1; }

tool=${TSMPC_IMPAIR:-}
if [[ -z $tool ]]; then
  if [[ -x $here/build/bin/tsmpc-impair ]]; then tool=$here/build/bin/tsmpc-impair; else tool=$(command -v tsmpc-impair || true); fi
fi
state=/run/tsmpc-impair/$netns
in_ns() { ip netns exec "$netns" "$@"; }
ipt() { in_ns iptables -w -t mangle "$@"; }

remove_rules() {
  local hook chain
  for hook in OUTPUT:TSMPC_IMPAIR_OUT INPUT:TSMPC_IMPAIR_IN; do
    chain=${hook#*:}
    ipt -S "$chain" >/dev/null 2>&1 || continue
    # Every jump to the chain, whatever interface it matched.
    while read -r rule; do
      # shellcheck disable=SC2086  # the rule's words, as iptables -S printed them
      ipt -D ${rule#-A } || true
    done < <(ipt -S "${hook%%:*}" | grep -- "-j $chain\$" || true)
    ipt -F "$chain"
    ipt -X "$chain"
  done
  # The base chains iptables-nft made for them, when nothing else is left in the table.
  if command -v nft >/dev/null && ! ipt -S | grep -q '^-[AN]'; then in_ns nft delete table ip mangle 2>/dev/null || true; fi
}

# Whether pid $1 is a tsmpc-impair that has not exited (one that has is a zombie until init
# reaps it, which can take seconds).
tool_running() {
  local stat
  stat=$(cat "/proc/$1/stat" 2>/dev/null) || return 1
  [[ $stat == "$1 (tsmpc-impair) "[^Z]* ]]
}

stop_tool() {
  [[ -f $state/pid ]] || return 0
  local pid tries
  pid=$(cat "$state/pid")
  if tool_running "$pid"; then
    kill -TERM "$pid" 2>/dev/null || true  # it may have exited since
    # Polled, not `tail --pid -f /dev/null`: tail prints whatever that file gets (a /dev/null
    # replaced by a regular file gets every redirection on the machine), and this is lift's stdout.
    for ((tries = 0; tries < 500; ++tries)); do
      tool_running "$pid" || break
      sleep 0.02
    done
    ! tool_running "$pid" || { echo "impair: tsmpc-impair ($pid) did not stop in 10 s" >&2; exit 1; }
  fi
  rm -f "$state/pid"
}

case $verb in
  lift)
    remove_rules
    stop_tool
    [[ -f $state/stats ]] && cat "$state/stats"
    rm -rf "$state"
    ;;
  apply)
    [[ -n $tool && -x $tool ]] || { echo "impair: tsmpc-impair not found (build it, or set TSMPC_IMPAIR)" >&2; exit 1; }
    in_ns test -e "/sys/class/net/$dev" || { echo "impair: --dev '$dev': no such interface in '$netns'" >&2; exit 1; }
    remove_rules
    stop_tool
    rm -rf "$state"
    mkdir -p "$state"
    # Bound before the rules exist: no packet waits for a reader that is not there yet.
    in_ns "$tool" run --queue "$queue" "${tool_args[@]}" --daemon --pid-file "$state/pid" --log "$state/log" \
      --stats "$state/stats" || { cat "$state/log" >&2 2> /dev/null || true; rm -rf "$state"; exit 1; }
    target=(-p udp -j NFQUEUE --queue-num "$queue" --queue-bypass)
    if [[ $direction != ingress ]]; then
      ipt -N TSMPC_IMPAIR_OUT
      ipt -A TSMPC_IMPAIR_OUT "${target[@]}"
      ipt -A OUTPUT -o "$dev" -j TSMPC_IMPAIR_OUT
    fi
    if [[ $direction != egress ]]; then
      ipt -N TSMPC_IMPAIR_IN
      ipt -A TSMPC_IMPAIR_IN "${target[@]}"
      ipt -A INPUT -i "$dev" -j TSMPC_IMPAIR_IN
    fi
    head -n 1 "$state/log"
    ;;
  status)
    if [[ -f $state/pid ]] && kill -0 "$(cat "$state/pid")" 2>/dev/null; then
      echo "tsmpc-impair running (pid $(cat "$state/pid")): $(head -n 1 "$state/log")"
    else
      echo "tsmpc-impair not running"
    fi
    for chain in TSMPC_IMPAIR_OUT TSMPC_IMPAIR_IN; do
      ipt -L "$chain" -v -n -x 2>/dev/null | sed "s/^/  /" || true
    done
    ;;
esac
