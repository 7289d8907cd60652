#!/usr/bin/env bash
# Side-by-side benchmark of towspread and LAMMPS on the same 2D tow model,
# state, time step and number of steps, plus a static-force
# cross-check. A benchmark only: nothing in `cargo test` needs LAMMPS.
#
# usage: bench/lammps/run.sh [N ...]          (default N: 3000)
# environment:
#   STEPS        timed steps per size (default max(20, 10^7 / N)); both
#                programs first warm up for STEPS/10 steps, untimed
#   REPEAT       timed runs per program and size, alternating (default 3);
#                the best of each is reported
#   CHECK_STEPS  damped steps before the force-check state (default 2000)
#   LMP          LAMMPS binary (default: lmp or lmp_serial on PATH)
#   TOWSPREAD    towspread binary (default: target/release/towspread)
#   OUT          work folder (default: target/lammps-bench)
#   RAYON_NUM_THREADS  towspread's threads (default 1: one core each,
#                LAMMPS runs serial with OMP_NUM_THREADS=1)
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
LMP=${LMP:-$(command -v lmp || command -v lmp_serial || true)}
if [ -z "$LMP" ]; then
    echo "run.sh: no LAMMPS binary (lmp / lmp_serial) on PATH; e.g. apt-get install lammps" >&2
    exit 2
fi
TOWSPREAD=${TOWSPREAD:-$root/target/release/towspread}
if [ ! -x "$TOWSPREAD" ]; then
    (cd "$root" && cargo build --release -j1)
fi
OUT=${OUT:-$root/target/lammps-bench}
REPEAT=${REPEAT:-3}
CHECK_STEPS=${CHECK_STEPS:-2000}
export OMP_NUM_THREADS=1
export RAYON_NUM_THREADS=${RAYON_NUM_THREADS:-1}
sizes=("$@")
[ ${#sizes[@]} -eq 0 ] && sizes=(3000)

mkdir -p "$OUT"
echo "LAMMPS: $LMP ($("$LMP" -h | grep -m1 '^Large-scale' | sed 's/.*Simulator - //'))"
echo "towspread: $TOWSPREAD, RAYON_NUM_THREADS=$RAYON_NUM_THREADS; LAMMPS serial, OMP_NUM_THREADS=1"
"$TOWSPREAD" bench --export-lammps "$OUT" --sizes "${sizes[@]}" --check-steps "$CHECK_STEPS"

lammps() { # data params warm steps log [dump]
    "$LMP" -nocite -screen none -log "$5" -in "$here/in.tow2d" \
        -var data "$1" -var params "$2" -var warm "$3" -var steps "$4" \
        -var dump "${6:-none}"
}

for n in "${sizes[@]}"; do
    cd "$OUT"
    steps=${STEPS:-$(( 10000000 / n > 20 ? 10000000 / n : 20 ))}
    warm=$(( steps / 10 > 1 ? steps / 10 : 1 ))
    h_mm=$(awk '$2 == "h_mm" {print $4}' "tow_$n.params")

    # Static forces of the check state (at rest, with contacts), both codes.
    lammps "check_$n.data" "tow_$n.params" 0 0 "check_${n}_lammps.log" "check_${n}_lammps.dump"
    "$TOWSPREAD" forces "check_$n.toml" --positions "check_${n}_positions.csv" \
        --height-mm "$h_mm" --out "check_${n}_towspread.csv" > /dev/null

    # Timings, alternating, back to back.
    for r in $(seq 1 "$REPEAT"); do
        lammps "tow_$n.data" "tow_$n.params" "$warm" "$steps" "lammps_${n}_$r.log"
        "$TOWSPREAD" bench --sizes "$n" --steps "$steps" --no-cases --json > "towspread_${n}_$r.json"
    done
    python3 "$here/report.py" "$n" "$steps" "$REPEAT"
done
