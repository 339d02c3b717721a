#!/usr/bin/env bash
# One entry point for a fresh Debian/Ubuntu machine with a Rust toolchain:
#   ./hac.sh ghv    set up, then run the main job on specs/ghv.spec (hac run: out/ghv/report.html)
#   ./hac.sh test   set up, then run the test suite (what CI runs)
#   ./hac.sh setup  set up only: system packages, the JSBSim venv (.venv/jsbsim) and the Python
#                   venv (.venv/python: maturin, numpy, pytest, python-control, FMPy and hac itself)
set -euo pipefail
cd "$(dirname "$0")"

# System packages later stages need: clarabel's SDP path links a system BLAS/LAPACK (OpenBLAS).
setup() {
    if ! command -v cargo >/dev/null 2>&1; then
        echo "hac.sh: cargo not found; install Rust (https://rustup.rs) and retry" >&2
        exit 1
    fi
    local missing=()
    dpkg -s libopenblas-dev >/dev/null 2>&1 || missing+=(libopenblas-dev)
    command -v pkg-config >/dev/null 2>&1 || missing+=(pkg-config)
    command -v readelf >/dev/null 2>&1 || missing+=(binutils)
    # The C target's tests compile the generated files as C99 and include the header from C++.
    command -v cc >/dev/null 2>&1 || missing+=(gcc)
    command -v c++ >/dev/null 2>&1 || missing+=(g++)
    # The browser test opens every report in headless Chromium (tests/browser.rs); the main job
    # does not need it.
    if [ "${HAC_BROWSER:-0}" = 1 ] && [ ! -x /usr/bin/chromium ]; then
        missing+=(chromium)
    fi
    # The Slurm test submits a small campaign as a job array to a single-node cluster on this
    # machine (tests/campaign_slurm.rs, examples/slurm/local-cluster.sh): slurmctld and slurmd,
    # and munge for their credentials. The main job does not need them either. By path: /usr/sbin
    # is not on a normal user's PATH.
    if [ "${HAC_SLURM:-0}" = 1 ]; then
        [ -x /usr/sbin/slurmctld ] || missing+=(slurm-wlm)
        [ -x /usr/sbin/munged ] || missing+=(munge)
    fi
    if ! ls /usr/lib/gcc/*/*/libgfortran.so >/dev/null 2>&1; then
        # The versioned libgfortran-N-dev that matches the installed compiler, whatever N is.
        local gf
        gf=$(apt-cache search --names-only '^libgfortran-[0-9]+-dev$' 2>/dev/null | awk '{print $1}' | sort -V | tail -n 1)
        [ -n "$gf" ] && missing+=("$gf")
    fi
    if [ ${#missing[@]} -gt 0 ]; then
        echo "hac.sh: installing ${missing[*]}" >&2
        local sudo=""
        [ "$(id -u)" -ne 0 ] && sudo="sudo"
        $sudo apt-get update -qq
        DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${missing[@]}" >/dev/null
    fi
}

# JSBSim, for `hac import jsbsim` and its tests: the official Python package in a venv of the
# repository's own (docs/jsbsim.md). Idempotent: an existing venv with the pinned version is kept.
JSBSIM_VERSION=1.3.3
jsbsim_venv() {
    local py=.venv/jsbsim/bin/python
    if [ -x "$py" ] && "$py" -c "import jsbsim, sys; sys.exit(jsbsim.__version__ != '$JSBSIM_VERSION')" 2>/dev/null; then
        return
    fi
    if ! command -v python3 >/dev/null 2>&1; then
        echo "hac.sh: python3 not found; install Python 3.10 or later for JSBSim" >&2
        exit 1
    fi
    echo "hac.sh: making .venv/jsbsim (pip install jsbsim==$JSBSIM_VERSION)" >&2
    python3 -m venv .venv/jsbsim
    .venv/jsbsim/bin/pip install --quiet --disable-pip-version-check "jsbsim==$JSBSIM_VERSION"
}

# The Python package's venv (python/, docs/python.md): the build backend and what the tests and
# the example use, pinned. Idempotent: an existing venv with these versions is kept.
# Playwright drives Debian's Chromium (its own browsers are never downloaded) and Pillow reads
# its screenshots, for the report's browser test.
PY_PACKAGES=(maturin==1.16.0 numpy==2.4.6 pytest==9.2.0 control==0.10.2 fmpy==0.3.32
    playwright==1.66.1 pillow==12.1.1)
python_venv() {
    local py=.venv/python/bin/python
    if [ -x "$py" ] && "$py" - "${PY_PACKAGES[@]}" <<'PY' 2>/dev/null; then
import sys
from importlib.metadata import version
sys.exit(any(version(p.split("==")[0]) != p.split("==")[1] for p in sys.argv[1:]))
PY
        return
    fi
    echo "hac.sh: making .venv/python (pip install ${PY_PACKAGES[*]})" >&2
    python3 -m venv .venv/python
    .venv/python/bin/pip install --quiet --disable-pip-version-check "${PY_PACKAGES[@]}"
}

# Build and install hac into .venv/python (`pip install ./python`, with the venv's maturin), then
# its tests and the example, against the release binary the Rust tests built.
python_package() {
    PATH="$PWD/.venv/python/bin:$PATH" .venv/python/bin/pip install --quiet \
        --disable-pip-version-check --no-build-isolation ./python
}
python_tests() {
    python_package
    HAC_BIN="$PWD/target/release/hac" .venv/python/bin/python -m pytest -q python/tests
    .venv/python/bin/python examples/python/b747.py
}

# The no_std consumer alone, so that no other member turns hac-runtime's `std` or hac-macros'
# `solve` on: the generated controllers must build against hac-runtime with default features
# off, from the committed design files (specs/*.offline.json) with no SDP solver, and the proc
# macro that made them must link no BLAS (docs/offline-designs.md).
offline_consumer() {
    cargo build --release -p hac-nostd-consumer
    if cargo tree -p hac-nostd-consumer -e normal,build --prefix none | grep -Eq '^(clarabel|openblas)'; then
        echo "hac.sh: the offline consumer's dependency tree has an SDP solver or a BLAS" >&2
        exit 1
    fi
    local so
    so=$(cargo build --release -p hac-nostd-consumer --message-format=json \
        | grep -o '"filenames":\["[^"]*libhac_macros-[^"]*"' | sed 's/.*\["//; s/"$//')
    if [ -z "$so" ] || [ ! -f "$so" ]; then
        echo "hac.sh: cannot find the offline consumer's proc macro (got '$so')" >&2
        exit 1
    fi
    if readelf -d "$so" | grep NEEDED | grep -Eiq 'blas|lapack|gfortran'; then
        echo "hac.sh: $so links a BLAS:" >&2
        readelf -d "$so" | grep NEEDED >&2
        exit 1
    fi
    echo "hac.sh: offline consumer built from design files; $(basename "$so") links no BLAS"
}

# The SDPs are tiny: OpenBLAS's threads only contend with the test harness's.
export OPENBLAS_NUM_THREADS="${OPENBLAS_NUM_THREADS:-1}"

case "${1:-}" in
    setup)
        HAC_BROWSER=1 HAC_SLURM=1 setup
        jsbsim_venv
        python_venv
        cargo build --release
        python_package
        ;;
    ghv)
        setup
        # Check, synthesise and certify, fly every scenario on the nonlinear GHV-like model and
        # write out/ghv/ (design.json, CSVs, PNG/SVG figures, report.html).
        cargo run --release --quiet -- run specs/ghv.spec
        ;;
    test)
        HAC_BROWSER=1 HAC_SLURM=1 setup
        jsbsim_venv
        python_venv
        cargo test --workspace --release
        offline_consumer
        python_tests
        ;;
    *)
        echo "usage: ./hac.sh ghv | test | setup" >&2
        exit 2
        ;;
esac
