#!/usr/bin/env bash
# Regenerate the figures of docs/figures (docs/reproduction.md, docs/robustness.md).
#
# Usage: bash docs/figures/make.sh [--populations] [--png]
#   --populations  also the two `hapbrake evaluate` figures (200 members × 4 controllers
#                  × 5 VE rates: 1.5 min on 2 cores; the others take seconds)
#   --png          also write PNG copies to target/figures-png/ (needs rsvg-convert,
#                  Debian package librsvg2-bin), to look at them as pictures
#
# Every figure is one command of the hapbrake binary (no test code): each line below is
# the command docs/*.md quotes under its figure.
set -euo pipefail
cd "$(dirname "$0")/../.."
populations=0 png=0
for a in "$@"; do
    case "$a" in
        --populations) populations=1 ;;
        --png) png=1 ;;
        *) echo "usage: bash docs/figures/make.sh [--populations] [--png]" >&2; exit 2 ;;
    esac
done
cargo build --release -p hapbrake --bin hapbrake
hb=target/release/hapbrake
f=docs/figures
sim() { echo "hapbrake sim $*"; "$hb" sim "$@" >/dev/null; }

sim --scenario sdof-spring --plot $f/sdof-spring.svg
sim --scenario wall-following --controller indirect --ve-rate 100 --plot $f/wall-following-100hz.svg
sim --scenario wall-following --controller indirect --ve-rate 20 --plot $f/wall-following-20hz.svg
sim --scenario wall-following --controller indirect --ve-rate 100 \
    --set controller.delta_e_nd=-0.001 --plot $f/wall-following-100hz-paper-delta-e-nd.svg
sim --scenario wall-following --controller indirect --ve-rate 100 \
    --set 'controller.velocity_deadband=[0.02,0.02]' --plot $f/wall-following-100hz-deadband-0.02.svg
sim --scenario wall-following --controller direct --ve-rate 100 --plot $f/wall-following-direct-100hz.svg
sim --scenario wall-following --controller bounded --ve-rate 100 --plot $f/wall-following-bounded-100hz.svg
sim --scenario wall-following --controller bounded --ve-rate 20 --plot $f/wall-following-bounded-20hz.svg
sim --scenario wall-following --controller bounded --ve-rate 100 \
    --set sim.hand.model=person --plot $f/wall-following-bounded-person-100hz.svg
sim --scenario tilted-wall --controller indirect --ve-rate 100 --plot $f/tilted-wall-100hz.svg
sim --scenario curved-wall --controller indirect --ve-rate 100 --plot $f/curved-wall-100hz.svg

if [ $populations = 1 ]; then
    echo "hapbrake evaluate (100, 20 Hz)"
    "$hb" evaluate --svg $f/robustness-100-20hz.svg --runs target/runs.json >/dev/null
    echo "hapbrake evaluate (10, 25, 50 Hz)"
    "$hb" evaluate --ve-rates 10,25,50 --svg $f/robustness-10-25-50hz.svg >/dev/null
fi

if [ $png = 1 ]; then
    mkdir -p target/figures-png
    for s in $f/*.svg; do
        rsvg-convert -w 1200 "$s" -o "target/figures-png/$(basename "${s%.svg}").png"
    done
    echo "PNG copies in target/figures-png/"
fi
