#!/usr/bin/env bash
# Runs the cargo-fuzz targets of fuzz/ (issue 9, hostile input), each for FUZZ_SECONDS, and
# prints a table: target, executions, result. Exits non-zero when a target crashed (a panic,
# a failed round trip, a sanitizer report, an input over the time or memory limit), naming
# the input that did it, kept in fuzz/artifacts/TARGET/.
#
# Usage: scripts/fuzz.sh [TARGET...]          (default: every target, `cargo fuzz list`)
# Environment:
#   FUZZ_SECONDS    seconds of fuzzing per target (default 30)
#   FUZZ_SANITIZER  address (default), none (faster: the decoders are safe Rust), leak, ...
#   FUZZ_TIMEOUT    seconds one input may take before it counts as a hang (default 25)
#   FUZZ_RSS_MB     memory limit, MB (default 2048)
#   FUZZ_BUILD      0: run the targets as last built, without building them (default 1)
#
# Installs what is missing: the nightly toolchain and cargo-fuzz. Builds in fuzz/target (its
# own target directory: the sanitizer flags would rebuild everything in the shared one).
# The corpora grow in fuzz/corpus/TARGET across runs; logs are in fuzz/logs/.
set -euo pipefail

here="$(cd "$(dirname "$0")/.." && pwd)"
cd "$here"

seconds="${FUZZ_SECONDS:-30}"
sanitizer="${FUZZ_SANITIZER:-address}"
timeout_s="${FUZZ_TIMEOUT:-25}"
rss_mb="${FUZZ_RSS_MB:-2048}"
triple="$(rustc -vV | sed -n 's/^host: //p')"

# Our own target directory and flags, whatever the caller (the Makefile) exported.
unset CARGO_TARGET_DIR RUSTFLAGS CARGO_BUILD_RUSTFLAGS
target_dir="$here/fuzz/target"

if ! rustup toolchain list | grep -q '^nightly'; then
    echo "fuzz: installing the nightly toolchain"
    rustup toolchain install nightly --profile minimal
fi
if ! cargo fuzz --version >/dev/null 2>&1; then
    echo "fuzz: installing cargo-fuzz"
    cargo install cargo-fuzz --locked
fi

# The same dependency versions as the workspace (cargo adds libfuzzer-sys).
if [ ! -f fuzz/Cargo.lock ] || [ Cargo.lock -nt fuzz/Cargo.lock ]; then
    cp Cargo.lock fuzz/Cargo.lock
fi

cd fuzz
if [ $# -gt 0 ]; then
    targets=("$@")
else
    mapfile -t targets < <(cargo +nightly fuzz list)
fi

mkdir -p logs
if [ "${FUZZ_BUILD:-1}" != 0 ]; then
    echo "fuzz: building the targets (sanitizer: $sanitizer; the first build takes a while)"
    cargo +nightly fuzz build --sanitizer "$sanitizer" --target-dir "$target_dir" >logs/build.txt 2>&1 || {
        tail -n 40 logs/build.txt >&2
        echo "fuzz: the build failed (all of it in fuzz/logs/build.txt)" >&2
        exit 1
    }
fi

# Seeds that are files of the repository: copied into the corpora (the targets write the
# binary seeds themselves, with the project's encoders, into $TAUFLOW_FUZZ_SEEDS).
seed_files() {
    case "$1" in
        scenario_toml) ls ../scenarios/*.toml ../tests/scenarios/*.toml ;;
        sweep_toml) ls ../sweeps/*.toml ;;
        bench_config) echo ../config/bench.toml ;;
        vehicle_config) echo ../config/vehicle.toml ;;
        groundstation_config) echo ../config/groundstation.toml ;;
    esac 2>/dev/null || true
}
seed() {
    local target="$1" corpus="$2" f n=0
    for f in $(seed_files "$target"); do
        cp "$f" "$corpus/file-$(basename "$f")"
    done
    case "$target" in
        link_json)
            # Every JSON example of the protocol's reference, one file per fenced block.
            awk -v dir="$corpus" '
                /^```json/ { n++; out = sprintf("%s/readme-%02d.json", dir, n); on = 1; next }
                /^```/ { on = 0; next }
                on { print > out }' ../protocol/README.md
            ;;
        operator_script)
            # The scenarios' mission scripts (`script = "..."` or a `"""` block).
            for f in ../scenarios/*.toml; do
                n=$((n + 1))
                awk '/^script *= *"""/ { on = 1; next }
                     on && /^"""/ { exit }
                     on { print }
                     /^script *= *"[^"]/ { sub(/^script *= *"/, ""); sub(/"$/, ""); print; exit }' \
                    "$f" >"$corpus/mission-$n.txt"
            done
            ;;
    esac
}

results=()
failed=0
for target in "${targets[@]}"; do
    corpus="corpus/$target"
    artifacts="artifacts/$target"
    log="logs/$target.txt"
    mkdir -p "$corpus" "$artifacts"
    seed "$target" "$corpus"
    before="$(ls "$artifacts" | wc -l)"
    echo "fuzz: $target for ${seconds}s"
    status=0
    # mcap's summary reader (upstream, via binrw) reserves the length a string claims before
    # reading it: a hostile file's 4 GB reserve that is never written. The memory used stays
    # bounded by -rss_limit_mb; only single reservations are allowed past it (fuzz/README.md).
    malloc_mb="$rss_mb"
    [ "$target" = recording ] && malloc_mb=$((rss_mb * 4))
    TAUFLOW_FUZZ_SEEDS="$corpus" "$target_dir/$triple/release/$target" \
        -max_total_time="$seconds" -timeout="$timeout_s" -rss_limit_mb="$rss_mb" \
        -malloc_limit_mb="$malloc_mb" \
        -print_final_stats=1 -artifact_prefix="$artifacts/" "$corpus" >"$log" 2>&1 || status=$?
    execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)"
    if [ -z "$execs" ]; then
        # A crash ends the run before the final stats: the last status line's count.
        execs="$(grep -o '^#[0-9]*' "$log" | tail -n 1 | tr -d '#')"
    fi
    if [ "$status" -eq 0 ]; then
        result="ok, no crash"
    else
        failed=1
        input="$(ls -t "$artifacts" | head -n 1)"
        if [ "$(ls "$artifacts" | wc -l)" -gt "$before" ] && [ -n "$input" ]; then
            result="CRASH: fuzz/$artifacts/$input"
        else
            result="FAILED (exit $status)"
        fi
        echo "fuzz: $target failed; the end of fuzz/$log:" >&2
        grep -m 1 -A 3 'panicked at\|ERROR: libFuzzer\|ERROR: AddressSanitizer' "$log" >&2 || tail -n 20 "$log" >&2
        [ -n "$input" ] && echo "fuzz: reproduce: (cd fuzz && cargo +nightly fuzz run -s $sanitizer $target $artifacts/$input)" >&2
    fi
    results+=("$(printf '%-22s %14s  %s' "$target" "${execs:-?}" "$result")")
done

{
    echo
    printf '%-22s %14s  %s\n' target executions result
    printf '%s\n' "${results[@]}"
    echo "($seconds s per target, sanitizer $sanitizer, $(date -u +%Y-%m-%dT%H:%MZ))"
} | tee logs/summary.txt
exit "$failed"
