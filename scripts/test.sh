#!/usr/bin/env bash
# The one test command of rea (CI runs it through .ci/run):
#   1. a Python virtual environment at .venv (made if missing) with requirements-test.txt,
#   2. cargo fmt --check,
#   3. cargo test --workspace --release,
#   4. the criterion benchmarks in a short mode (a smoke test, not a measurement),
#   5. the Python extension built into the venv (maturin develop --release),
#   6. pytest (tests/python).
# Every step runs even if an earlier one failed (except when the venv cannot be made); the
# script exits non-zero if any failed and lists which.
#
# Release everywhere: the extension must be built optimised anyway, and `cargo test
# --release` then reuses the same compiled dependencies (nalgebra, faer, pyo3, ...) instead of
# compiling all of them a second time in the dev profile; on 2 cores that is the faster
# total, and the property tests on random trees run several times faster optimised.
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
run "cargo test --workspace --release" cargo test --workspace --release || true

benches() {
    if compgen -G "benches/*.rs" >/dev/null; then
        cargo bench -p rea-core -- --warm-up-time 0.2 --measurement-time 0.5
    else
        echo "no benches/*.rs"
    fi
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
