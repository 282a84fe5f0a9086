#!/usr/bin/env bash
# The one test command of rea (CI runs it through .ci/run):
#   1. a Python virtual environment at .venv (made if missing) with requirements-test.txt,
#   2. cargo fmt --check, and cargo clippy (all targets, warnings are errors) if clippy is
#      installed (a visible skip otherwise: it is a rustup component, not always present),
#   3. cargo test --workspace --release (with tests/rust/layering.rs, the check that no module
#      of rea-core imports a higher layer of the table in its lib.rs),
#   4. `rea bench paper --quick`: the paper benchmark's CI subset, failing on a headline claim,
#   5. the criterion benchmarks in a short mode (0.2 s warm-up, 0.5 s measurement each),
#   6. the Python extension built into the venv (maturin develop --release),
#   7. pytest (tests/python).
# Every step runs even if an earlier one failed (except when the venv cannot be made); the
# script exits non-zero if any failed and lists which.
#
# Release everywhere. Measured on 2 cores from a clean target/: `cargo test --workspace
# --release` built in 283 s and ran in ~2 s, and the benches reuse its artifacts; in the dev
# profile the build took 456 s, the tests ran 206 s (optimisation and simulation tests are
# slow unoptimised), and the extension and benches still needed a release build (300 s).
#
# Environment: REA_VENV (default .venv), PYTHON (interpreter that makes the venv, default
# python3), CARGO_TARGET_DIR (default target/).
set -euo pipefail

cd "$(dirname "${BASH_SOURCE[0]}")/.."
ROOT=$PWD
VENV=${REA_VENV:-$ROOT/.venv}
PYTHON=${PYTHON:-python3}
START=$SECONDS
FAILED=()

step() { printf '\n==> %s  (at %ds)\n' "$1" "$((SECONDS - START))"; }
run() {
    local name=$1
    shift
    step "$name"
    if ! "$@"; then
        echo "!!! FAILED: $name"
        FAILED+=("$name")
        return 1
    fi
}

step "Python environment in $VENV"
if [ ! -x "$VENV/bin/python" ]; then
    "$PYTHON" -m venv "$VENV"
fi
# shellcheck disable=SC1091
source "$VENV/bin/activate"
python -m pip install --quiet --disable-pip-version-check -r requirements-test.txt
python --version

run "cargo fmt --all --check" cargo fmt --all -- --check || true
if cargo clippy --version >/dev/null 2>&1; then
    run "cargo clippy --workspace --all-targets --release -D warnings" \
        cargo clippy --workspace --all-targets --release -- -D warnings || true
else
    step "cargo clippy"
    echo "SKIPPED: cargo clippy is not installed (rustup component add clippy)"
fi
run "cargo test --workspace --release" cargo test --workspace --release || true

paper_quick() {
    # Five trials (two at 9 mm noise, one with a 25 mm offset, subject01's kinematics without
    # and with noise) and the headline claims of rea_core::paper::claims; exit code 3 if one
    # fails. Measured: 30-38 s wall on the 2-core VM at load average 6 (after the release
    # build of cargo test). Output goes to a temporary directory: the committed
    # benches/paper results are not touched. The recorded-kinematics trials need the shared
    # data (../shared/data, outside the repository) and are skipped, visibly, without it.
    local out rc=0 kin=()
    out=$(mktemp -d)
    local mot=../shared/data/opensim-gait2354-subject01/subject01_walk1_ik.mot
    if [ -f "$mot" ]; then
        kin=(--kinematics "$mot")
    else
        echo "skipping the recorded-kinematics trials: $mot not found"
    fi
    cargo run --release --quiet -p rea-cli -- bench paper --quick --out "$out" ${kin[@]+"${kin[@]}"} || rc=$?
    rm -rf "$out"
    return "$rc"
}
run "rea bench paper --quick" paper_quick || true

benches() {
    # Every criterion bench target of the workspace, with short warm-up and measurement
    # times: a check that they build and run, with indicative numbers. `--profile release`
    # reuses what `cargo test --release` compiled (the bench profile would compile every
    # dependency again); `--bench NAME` keeps the criterion options away from libtest.
    local targets
    targets=$(cargo metadata --no-deps --format-version 1 | python -c '
import json, sys
meta = json.load(sys.stdin)
print(" ".join("--bench " + t["name"] for p in meta["packages"] for t in p["targets"] if "bench" in t["kind"]))
')
    if [ -z "$targets" ]; then
        echo "no bench targets"
        return 0
    fi
    # shellcheck disable=SC2086
    cargo bench --workspace --profile release $targets -- --warm-up-time 0.2 --measurement-time 0.5
}
run "cargo bench (short)" benches || true

pytest_step() {
    local rc=0
    python -m pytest || rc=$?
    if [ "$rc" -eq 5 ]; then
        echo "pytest collected no tests (tests/python empty or everything deselected)"
    fi
    return "$rc"
}
if run "Python extension (maturin develop --release)" maturin develop --release; then
    run "pytest" pytest_step || true
else
    echo "!!! pytest not run: the extension did not build"
    FAILED+=("pytest (not run)")
fi

printf '\n==> done in %ds\n' "$((SECONDS - START))"
if [ "${#FAILED[@]}" -gt 0 ]; then
    printf '!!! failed steps:\n'
    printf '  - %s\n' "${FAILED[@]}"
    exit 1
fi
echo "all steps passed"
