#!/usr/bin/env bash
# The brake-board firmware (firmware/board, docs/board.md), end to end:
#   1. host tests of the board logic over the mock HAL (unit, property, doc tests);
#   2. fmt + clippy (-D warnings) of the library (host) and both firmware targets;
#   3. builds for thumbv7em-none-eabihf: the QEMU target and the NUCLEO-F446RE target
#      (with and without the force sensor);
#   4. footprint of the real-board build: flash ≤ 32 KiB, static RAM ≤ 8 KiB, no f64
#      soft-float routine linked (arm-none-eabi-size / -nm);
#   5. HIL: `hapbrake run --backend serial:PTY` against the firmware under
#      qemu-system-arm -M mps2-an386, SIGKILL and the watchdog, fault injection, clock
#      (firmware/board/tools/hil.py);
#   6. instructions of one Command → Feedback under `-icount shift=0`;
#   7. the firmware built for 1 and 3 brakes (HAPBRAKE_BRAKES, protocol 2.0): the NUCLEO
#      3-brake build's footprint within the limits, and a HIL of each under QEMU:
#      `hapbrake run --device FILE` on it (a description of its brakes), then the
#      protocol by two independent clients — tools/hil_brakes.py (Python stdlib,
#      written from docs/protocol.md) and crates/hw's examples/board_client (the Rust
#      codec) — plus the planar `hapbrake run`'s refusal of the count (exit 2).
#
# Installs what it needs (the rustup target; qemu-system-arm and binutils-arm-none-eabi
# with apt when missing). Exits non-zero on any failure. The report is also written to
# firmware/board/target/board-report.txt. Takes ≈ 2.3 min cold before the 1- and 3-brake
# builds (+ 3 LTO builds, ≈ 50 s each), 73 s warm with both HILs (2 cores, load 2).
#
# Environment: HAPBRAKE_BIN=path uses that hapbrake binary (default: build the debug one,
# which reuses the workspace's test build); BOARD_LINT=0 skips fmt/clippy.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
BOARD="$ROOT/firmware/board"
TARGET=thumbv7em-none-eabihf
TD="$BOARD/target"
FLASH_LIMIT=32768
RAM_LIMIT=8192
mkdir -p "$TD"
REPORT="$TD/board-report.txt"
: >"$REPORT"
passed=0
failed=0
say() { echo "$*" | tee -a "$REPORT"; }
ok() {
    passed=$((passed + 1))
    say "ok   $*"
}
fail() {
    failed=$((failed + 1))
    say "FAIL $*"
}
step() { echo "== $*" >&2; }

step "tools"
# shellcheck source=arm-tools.sh
source "$ROOT/.ci/arm-tools.sh"
command -v python3 >/dev/null || { echo ".ci/board.sh: python3 is needed" >&2; exit 1; }

cd "$BOARD"
step "host tests (board logic over the mock HAL)"
if cargo test -p hapbrake-board 2>&1 | tee "$TD/host-tests.log" | grep -E "^test result|FAILED|panicked" >&2 &&
    ! grep -q "FAILED\|error\[" "$TD/host-tests.log"; then
    ok "host tests: $(grep -E '^test result' "$TD/host-tests.log" | awk '{p += $4} END {print p}') passed"
else
    fail "host tests (see $TD/host-tests.log)"
fi

if [[ "${BOARD_LINT:-1}" == 1 ]]; then
    step "fmt + clippy"
    if cargo fmt --all -- --check >/dev/null 2>&1; then ok "rustfmt"; else fail "rustfmt --check (firmware/board)"; fi
    if cargo clippy -p hapbrake-board --all-targets -- -D warnings >"$TD/clippy.log" 2>&1 &&
        cargo clippy --target "$TARGET" -p hapbrake-board-qemu -- -D warnings >>"$TD/clippy.log" 2>&1 &&
        cargo clippy --target "$TARGET" -p hapbrake-board-nucleo -- -D warnings >>"$TD/clippy.log" 2>&1 &&
        cargo clippy --target "$TARGET" -p hapbrake-board-nucleo --features force-sensor -- -D warnings >>"$TD/clippy.log" 2>&1; then
        ok "clippy -D warnings (library on the host, library and both targets on $TARGET)"
    else
        tail -30 "$TD/clippy.log" >&2
        fail "clippy (see $TD/clippy.log)"
    fi
fi

# One package per cargo invocation: the nucleo target turns on cortex-m-rt's `device`
# feature (through the PAC), which feature unification would impose on the QEMU target.
step "build for $TARGET"
QEMU_ELF="$TD/$TARGET/release/hapbrake-board-qemu"
NUCLEO_ELF="$TD/$TARGET/release/hapbrake-board-nucleo"
if cargo build --release --target "$TARGET" -p hapbrake-board-nucleo --features force-sensor >"$TD/build.log" 2>&1 &&
    cp "$NUCLEO_ELF" "$TD/hapbrake-board-nucleo-force.elf" &&
    cargo build --release --target "$TARGET" -p hapbrake-board-nucleo >>"$TD/build.log" 2>&1 &&
    cargo build --release --target "$TARGET" -p hapbrake-board-qemu >>"$TD/build.log" 2>&1; then
    ok "firmware builds (QEMU target; NUCLEO-F446RE with and without force sensor)"
else
    tail -30 "$TD/build.log" >&2
    fail "firmware build (see $TD/build.log)"
    say "board: $passed passed, $failed failed"
    exit 1
fi

step "footprint"
sect() { arm-none-eabi-size -A "$1" | awk -v s="$2" '$1 == s { print $2; f = 1 } END { if (!f) print 0 }'; }
flash() { echo $(($(sect "$1" .vector_table) + $(sect "$1" .text) + $(sect "$1" .rodata) + $(sect "$1" .data))); }
ram() { echo $(($(sect "$1" .data) + $(sect "$1" .bss) + $(sect "$1" .uninit))); }
F64_RE='__aeabi_d[a-z0-9]*|__aeabi_(f|i|l|ui|ul)2d|__(add|sub|mul|div|neg|extendsf|truncdfsf|fix|fixuns|float|floatun|eq|ne|lt|le|gt|ge|unord|cmp)[a-z]*df[0-9a-z]*'
for elf in "$NUCLEO_ELF" "$TD/hapbrake-board-nucleo-force.elf"; do
    name=$(basename "$elf")
    fl=$(flash "$elf")
    rm_=$(ram "$elf")
    if ((fl <= FLASH_LIMIT && rm_ <= RAM_LIMIT)); then
        ok "footprint $name: flash $fl B (limit $FLASH_LIMIT), static RAM $rm_ B (limit $RAM_LIMIT)"
    else
        fail "footprint $name: flash $fl B (limit $FLASH_LIMIT), static RAM $rm_ B (limit $RAM_LIMIT)"
    fi
    f64=$(arm-none-eabi-nm "$elf" | awk '{ print $NF }' | grep -E "^($F64_RE)$" | sort -u | tr '\n' ' ' || true)
    if [[ -z "$f64" ]]; then ok "$name: no f64 soft-float routine linked"; else fail "$name links f64 soft-float: $f64"; fi
done
say "qemu target: flash $(flash "$QEMU_ELF") B, static RAM $(ram "$QEMU_ELF") B (plant, report and self-test included)"
say "largest symbols of the NUCLEO build (bytes):"
arm-none-eabi-nm -C --size-sort -S -t d "$NUCLEO_ELF" | awk '$2 + 0 >= 400 { n = $2 + 0; $1 = ""; $2 = ""; $3 = ""; sub(/^ +/, ""); printf "  %6d  %s\n", n, $0 }' |
    sort -rn | head -12 | tee -a "$REPORT"

step "hapbrake binary"
if [[ -n "${HAPBRAKE_BIN:-}" ]]; then
    HB="$HAPBRAKE_BIN"
else
    (cd "$ROOT" && cargo build -p hapbrake --bin hapbrake >"$TD/hapbrake-build.log" 2>&1) ||
        { tail -20 "$TD/hapbrake-build.log" >&2; fail "building hapbrake"; }
    HB="$ROOT/target/debug/hapbrake"
fi

step "hapbrake-hw's board_client (the Rust protocol-level client)"
(cd "$ROOT" && cargo build -p hapbrake-hw --example board_client >"$TD/board-client-build.log" 2>&1) ||
    { tail -20 "$TD/board-client-build.log" >&2; fail "building board_client"; }
CLIENT="$ROOT/target/debug/examples/board_client"

step "HIL under qemu-system-arm"
hil() {
    # bounded: the whole HIL takes ≈ 20 s; a hang fails instead of blocking CI
    timeout 240 python3 "$BOARD/tools/hil.py" "$@" 2>&1 | tee -a "$REPORT" >"$TD/hil-last.log" || true
    cat "$TD/hil-last.log"
    local p f
    p=$(sed -n 's/^board HIL: \([0-9]*\) passed, \([0-9]*\) failed$/\1/p' "$TD/hil-last.log")
    f=$(sed -n 's/^board HIL: \([0-9]*\) passed, \([0-9]*\) failed$/\2/p' "$TD/hil-last.log")
    passed=$((passed + ${p:-0}))
    failed=$((failed + ${f:-1}))
}
hil --elf "$QEMU_ELF" --hapbrake "$HB" --report "$TD/firmware-uart1.txt"
step "instructions under -icount shift=0"
hil --icount --elf "$QEMU_ELF" --report "$TD/firmware-uart1-icount.txt"

# The firmware for other brake counts (docs/board.md, "Building for n brakes"): each in
# its own target directory (the count is a build-time constant).
for n in 1 3; do
    step "firmware for $n brake(s)"
    TDN="$TD/brakes-$n"
    # the NUCLEO build only for 3 (the footprint limit is issue 19's for 3 brakes; each
    # LTO build costs ≈ 50 s on 2 cores)
    nucleo=()
    ((n == 3)) && nucleo=(-p hapbrake-board-nucleo)
    if HAPBRAKE_BRAKES=$n cargo build --release --target "$TARGET" -p hapbrake-board-qemu --target-dir "$TDN" >"$TD/build-$n.log" 2>&1 &&
        { ((n != 3)) || HAPBRAKE_BRAKES=$n cargo build --release --target "$TARGET" "${nucleo[@]}" --target-dir "$TDN" >>"$TD/build-$n.log" 2>&1; }; then
        ok "firmware builds for $n brake(s) (QEMU target$( ((n == 3)) && echo ', NUCLEO-F446RE'))"
    else
        tail -30 "$TD/build-$n.log" >&2
        fail "firmware build for $n brake(s) (see $TD/build-$n.log)"
        continue
    fi
    if ((n == 3)); then
        elf="$TDN/$TARGET/release/hapbrake-board-nucleo"
        fl=$(flash "$elf")
        rm_=$(ram "$elf")
        if ((fl <= FLASH_LIMIT && rm_ <= RAM_LIMIT)); then
            ok "footprint NUCLEO, $n brakes: flash $fl B (limit $FLASH_LIMIT), static RAM $rm_ B (limit $RAM_LIMIT)"
        else
            fail "footprint NUCLEO, $n brakes: flash $fl B (limit $FLASH_LIMIT), static RAM $rm_ B (limit $RAM_LIMIT)"
        fi
    fi
    qelf="$TDN/$TARGET/release/hapbrake-board-qemu"
    say "qemu target, $n brake(s): flash $(flash "$qelf") B, static RAM $(ram "$qelf") B"
    timeout 240 python3 "$BOARD/tools/hil_brakes.py" --elf "$qelf" --brakes "$n" --seconds 3 \
        --hapbrake "$HB" --client "$CLIENT" --report "$TD/firmware-uart1-$n.txt" 2>&1 |
        tee -a "$REPORT" >"$TD/hil-last.log" || true
    cat "$TD/hil-last.log"
    p=$(sed -n 's/^board HIL ([0-9]* brakes): \([0-9]*\) passed, \([0-9]*\) failed$/\1/p' "$TD/hil-last.log")
    f=$(sed -n 's/^board HIL ([0-9]* brakes): \([0-9]*\) passed, \([0-9]*\) failed$/\2/p' "$TD/hil-last.log")
    passed=$((passed + ${p:-0}))
    failed=$((failed + ${f:-1}))
done

say "board: $passed passed, $failed failed"
((failed == 0))
