#!/usr/bin/env bash
# The README's emulator pairs, N times each, and the tally:
#
#   hapbrake emulate --protocol serial --pty   +  hapbrake run --backend serial:/dev/pts/N --json
#   hapbrake emulate --protocol slcan  --pty   +  hapbrake run --backend slcan:/dev/pts/N  --json
#
# with the default settings (no --set, no extra emulator options), each run --duration S.
#
#   .ci/pairs.sh [N [S]]          N pairs of each (20), S seconds each (10)
#   PAIRS_PROTOCOLS="slcan" .ci/pairs.sh 5 3
#   PAIRS_ASSERT=causes .ci/pairs.sh 3 3   (CI: fail only on a failure that names no cause)
#   PAIRS_ASSERT=19/20  .ci/pairs.sh 20 10 (issue 11 item 7: ≥ 19 of 20 complete per protocol)
#   PAIRS_TRACE=1 .ci/pairs.sh 5 10        (a failed pair also prints what the emulator's
#                                           --trace saw: its own longest stall, and the
#                                           longest wait from an answer to the next command)
#
# Prints one line per run (exit code, ticks, missed deadlines, the error line of a run
# that did not complete), the load (uptime) before and after, and per protocol the tally
# with the causes of the failures (docs/emulator.md): "the host stalled" or "the device
# answered late" (the drivers' verdict, hapbrake_hw::wait), the board's watchdog (no
# command reached it in time), or the host's loop fell behind (hapbrake-rt's
# loop.max_consecutive_misses); anything else is counted as NO CAUSE NAMED. Uses the release binary (built if missing: `cargo build --release -p hapbrake`).
set -euo pipefail
cd "$(dirname "$0")/.."
N=${1:-20}
S=${2:-10}
PROTOCOLS=${PAIRS_PROTOCOLS:-serial slcan}
ASSERT=${PAIRS_ASSERT:-none}
BIN=${HAPBRAKE_BIN:-target/release/hapbrake}
if [[ -z ${HAPBRAKE_BIN:-} ]]; then
    cargo build -q --release -p hapbrake
fi
work=$(mktemp -d -t hapbrake-pairs-XXXXXX)
emu_pid=
cleanup() {
    if [[ -n $emu_pid ]]; then kill "$emu_pid" 2>/dev/null || true; wait "$emu_pid" 2>/dev/null || true; fi
    rm -rf "$work"
}
trap cleanup EXIT

echo "pairs: $N × ${S} s per protocol ($PROTOCOLS); load before: $(uptime)"
status=0
for proto in $PROTOCOLS; do
    ok=0
    : >"$work/causes"
    for i in $(seq 1 "$N"); do
        # (removed first: read before the new emulator's shell truncated it, the old file
        # would announce the previous, closed pty)
        rm -f "$work/trace.csv" "$work/emu.out" "$work/emu.err"
        trace=()
        if [[ -n ${PAIRS_TRACE:-} ]]; then trace=(--trace "$work/trace.csv"); fi
        "$BIN" emulate --protocol "$proto" --pty "${trace[@]}" ${PAIRS_EMU_ARGS:-} >"$work/emu.out" 2>"$work/emu.err" &
        emu_pid=$!
        pty=
        for _ in $(seq 1 200); do
            # (the file may not exist yet: the emulator's shell creates it; sed fails then)
            pty=$(sed -n 's/^pty: //p' "$work/emu.out" 2>/dev/null || true)
            [[ -n $pty ]] && break
            sleep 0.05
        done
        if [[ -z $pty ]]; then
            echo "$proto $i: the emulator announced no pty: $(cat "$work/emu.err")"
            echo "emulator did not start" >>"$work/causes"
            kill "$emu_pid" 2>/dev/null || true; wait "$emu_pid" 2>/dev/null || true; emu_pid=
            continue
        fi
        rc=0
        timeout $((S + 30)) "$BIN" run --backend "$proto:$pty" --duration "$S" --json \
            >"$work/run.json" 2>"$work/run.err" || rc=$?
        kill "$emu_pid" 2>/dev/null || true; wait "$emu_pid" 2>/dev/null || true; emu_pid=
        ticks=$(grep -o '"ticks":[0-9]*' "$work/run.json" | head -1 | cut -d: -f2 || true)
        missed=$(grep -o '"missed_deadlines":[0-9]*' "$work/run.json" | head -1 | cut -d: -f2 || true)
        if [[ $rc == 0 ]]; then
            ok=$((ok + 1))
            echo "$proto $i: exit 0, ticks ${ticks:-?}, missed deadlines ${missed:-?}"
        else
            line=$(grep -v '^hapbrake: warning' "$work/run.err" | grep -m1 . || echo "(no message)")
            echo "$proto $i: exit $rc, ticks ${ticks:-?}, missed deadlines ${missed:-?}: $line"
            if grep -qv '^hapbrake emulate: [0-9]* commands' "$work/emu.err"; then
                sed 's/^/   emulator: /' "$work/emu.err"
            fi
            if [[ -n ${PAIRS_TRACE:-} && -s $work/trace.csv ]]; then
                awk -F, 'NR > 2 && $1 ~ /^[0-9]+$/ {
                        if ($4 > g) g = $4
                        w = $2 - s; if (w > m) { m = w; at = $1 }
                    }
                    $1 ~ /^[0-9]+$/ { s = $3 }
                    END { printf "   emulator trace: its own longest stall %.1f ms; longest wait from an answer to the next command %.1f ms (before command %d)\n", g / 1000, m / 1000, at }' "$work/trace.csv"
            fi
            if [[ $line == *"the host stalled"* ]]; then
                echo "the host stalled (driver: its thread did not run during the wait)" >>"$work/causes"
            elif [[ $line == *"the device answered late"* ]]; then
                echo "the device answered late (driver: the host ran, no answer within the timeout)" >>"$work/causes"
            elif [[ $line == *"board watchdog tripped"* ]]; then
                echo "the board's watchdog: no command reached it within its timeout (the link or the host was late)" >>"$work/causes"
            elif [[ $line == *"consecutive missed deadlines"* ]]; then
                echo "the host's loop fell behind (rt: loop.max_consecutive_misses)" >>"$work/causes"
            else
                echo "NO CAUSE NAMED: $line" >>"$work/causes"
            fi
        fi
    done
    echo "== $proto: $ok of $N completed"
    if [[ -s $work/causes ]]; then
        sort "$work/causes" | uniq -c | sed 's/^/   failures: /'
    fi
    case $ASSERT in
        causes)
            if grep -q '^NO CAUSE NAMED\|^emulator did not start' "$work/causes"; then
                echo "FAIL: a $proto pair failed without naming its cause"
                status=1
            fi ;;
        */*)
            need=${ASSERT%/*}
            of=${ASSERT#*/}
            if (( ok * of < need * N )); then
                echo "FAIL: $proto: $ok of $N completed, $ASSERT required"
                status=1
            fi ;;
    esac
done
echo "load after: $(uptime)"
exit $status
