#!/usr/bin/env bash
# The MPI/PETSc environment of sparse_meshfree.distributed, made from nothing.
#
#   bash tools/mpi.sh setup              # Debian's petsc4py/mpi4py + the venv .venv-mpi/
#   bash tools/mpi.sh test [PYTEST ARGS] # the distributed tests on 1, 2 and 3 ranks
#   bash tools/mpi.sh exec -n 2 CMD ...  # mpiexec CMD with the venv and the environment below
#   bash tools/mpi.sh run CMD ...        # CMD (one process) with the same environment
#   bash tools/mpi.sh env                # print the environment (eval "$(bash tools/mpi.sh env)")
#
# PyPI has no PETSc wheels, and building PETSc takes far too long here, so this uses
# Debian's packages, built for Debian's own Python 3.11 (/usr/bin/python3, not a pyenv
# python3 first on PATH): python3-petsc4py (PETSc 3.18 with hypre) and python3-mpi4py
# (OpenMPI 4.1). The venv is made from that interpreter with --system-site-packages, so it
# sees them, and takes numpy<2 (petsc4py there is built against numpy 1.24); pip gives it
# scipy, pyamg, matplotlib and the test extras. PETSC_DIR names the real-number build
# (python3-petsc4py-real3.18); OpenMPI refuses root without the two OMPI_ALLOW_RUN_AS_ROOT
# variables and needs --oversubscribe for more ranks than cores.
#
# SPARSE_MESHFREE_MPI_VENV overrides the venv's place (default: .venv-mpi/ of the checkout).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${SPARSE_MESHFREE_MPI_VENV:-$ROOT/.venv-mpi}"
PACKAGES=(python3-petsc4py python3-mpi4py python3-venv)
RANKS=(1 2 3)

die() { echo "tools/mpi.sh: $*" >&2; exit 2; }

petsc_dir() {
    # the real-number PETSc build that holds petsc4py (its lib/python3/dist-packages)
    dpkg -L python3-petsc4py-real3.18 2>/dev/null \
        | sed -n 's#/lib/python3/dist-packages/petsc4py$##p' | head -n 1
}

environment() {
    local pd
    pd="$(petsc_dir)"
    [ -n "$pd" ] || die "python3-petsc4py-real3.18 is not installed: run 'bash tools/mpi.sh setup'"
    export PETSC_DIR="$pd"
    export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
    # one thread per rank: the ranks are the parallelism (BLAS, numba, the lambda product)
    export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1
    export NUMBA_NUM_THREADS=1 SPARSE_MESHFREE_THREADS=1
    # shared-memory transport only: no network interfaces are probed
    export OMPI_MCA_btl="self,vader" OMPI_MCA_btl_vader_single_copy_mechanism=none
    # ranks waiting in MPI yield the core (more ranks than cores: --oversubscribe)
    export OMPI_MCA_mpi_yield_when_idle=1
    export PATH="$VENV/bin:$PATH"
}

need_venv() {
    [ -x "$VENV/bin/python" ] || die "no venv at $VENV: run 'bash tools/mpi.sh setup' first"
}

setup() {
    local missing=()
    for p in "${PACKAGES[@]}"; do
        dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
    done
    if [ "${#missing[@]}" -gt 0 ]; then
        local sudo=()
        [ "$(id -u)" -eq 0 ] || sudo=(sudo)
        echo "tools/mpi.sh: apt-get install ${missing[*]}" >&2
        "${sudo[@]}" apt-get update -qq
        DEBIAN_FRONTEND=noninteractive "${sudo[@]}" apt-get install -y -qq "${missing[@]}" \
            >/dev/null
    fi
    environment
    if [ ! -x "$VENV/bin/python" ]; then
        /usr/bin/python3 -m venv --system-site-packages "$VENV"
    fi
    "$VENV/bin/python" -m pip install -q --disable-pip-version-check "numpy<2" \
        -e "$ROOT[test]"
    "$VENV/bin/python" - <<'EOF'
import mpi4py, numpy, petsc4py, scipy, pyamg
petsc4py.init()
from petsc4py import PETSc
v = ".".join(map(str, PETSc.Sys.getVersion()))
print(f"tools/mpi.sh: numpy {numpy.__version__}, scipy {scipy.__version__}, "
      f"pyamg {pyamg.__version__}, petsc4py {petsc4py.__version__} (PETSc {v}), "
      f"mpi4py {mpi4py.__version__}")
EOF
}

run_tests() {
    need_venv
    environment
    cd "$ROOT"
    local n
    for n in "${RANKS[@]}"; do
        echo "== tests/distributed on $n rank(s)"
        # every rank runs the same tests; rank 0 reports, the others only their failures
        # (tests/distributed/conftest.py); a hang is cut after 15 minutes
        timeout 900 mpiexec --oversubscribe -n "$n" bash "$ROOT/tools/mpi.sh" _rank_pytest \
            -q -p no:cacheprovider --color=no tests/distributed "$@"
    done
}

rank_pytest() {
    local rank="${OMPI_COMM_WORLD_RANK:-0}" log status=0
    if [ "$rank" -eq 0 ]; then
        exec python -m pytest "$@"
    fi
    log="$(mktemp)"
    python -m pytest "$@" >"$log" 2>&1 || status=$?
    if [ "$status" -ne 0 ]; then
        echo "== rank $rank failed (exit $status):"
        tail -n 60 "$log"
    fi
    rm -f "$log"
    return "$status"
}

cmd="${1:-}"
[ $# -gt 0 ] && shift
case "$cmd" in
    setup) setup ;;
    test) run_tests "$@" ;;
    _rank_pytest) rank_pytest "$@" ;;
    exec) need_venv; environment; cd "$ROOT"; exec mpiexec --oversubscribe "$@" ;;
    run) need_venv; environment; exec "$@" ;;
    env) environment
         printf 'export %s=%q\n' PETSC_DIR "$PETSC_DIR" PATH "$PATH" \
             OMPI_ALLOW_RUN_AS_ROOT 1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM 1 ;;
    *) die "usage: bash tools/mpi.sh {setup|test|exec|run|env} [args]" ;;
esac
