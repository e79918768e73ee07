#!/usr/bin/env bash
# Install the peers of benchmarks/peers/peers.py, each in a virtual environment of its own
# (outside jaxfsi's dependencies), under $JAXFSI_PEERS (default ~/.cache/jaxfsi-peers):
#   pysph/    PySPH 1.0b2 (Cython, a C++ compiler; OpenMP through the compiler's -fopenmp)
#   jax-sph/  jax-sph 0.1.0 (Python 3.10: $PYTHON310, default python3.10) with its v0.1.0
#             source (main.py, cases/db.py, cases/db.yaml) in jax-sph/src: cloned from GitHub,
#             or copied from $JAX_SPH_SRC (a checkout of tag v0.1.0)
# Either may fail on its own (a missing compiler or Python 3.10): peers.py skips a peer
# whose environment is missing, with a message.
#   bash benchmarks/peers/setup.sh            # both
#   bash benchmarks/peers/setup.sh pysph      # one
set -uo pipefail
root="${JAXFSI_PEERS:-$HOME/.cache/jaxfsi-peers}"
mkdir -p "$root"
want="${1:-all}"

setup_pysph() {
  local env="$root/pysph"
  python3 -m venv "$env" && . "$env/bin/activate" || return 1
  pip install -q --upgrade pip &&
    pip install -q "numpy>=2,<3" "cython>=3" mako beaker pytools cyarray "compyle>=0.8" setuptools wheel &&
    pip install -q --no-build-isolation "pysph==1.0b2" &&
    python -c "import pysph; print('PySPH', pysph.__version__, 'in', '$env')"
  local rc=$?
  deactivate
  return $rc
}

setup_jax_sph() {
  local env="$root/jax-sph" py="${PYTHON310:-python3.10}"
  command -v "$py" >/dev/null || { echo "jax-sph 0.1.0 needs Python 3.10: set PYTHON310"; return 1; }
  "$py" -m venv "$env" && . "$env/bin/activate" || return 1
  pip install -q --upgrade pip && pip install -q "jax-sph==0.1.0" "jax[cpu]==0.4.29" "jaxlib==0.4.29" \
    "numpy<2" || { deactivate; return 1; }
  rm -rf "$env/src"
  if [ -n "${JAX_SPH_SRC:-}" ]; then
    cp -r "$JAX_SPH_SRC" "$env/src"
  else
    git clone -q --depth 1 --branch v0.1.0 https://github.com/tumaer/jax-sph "$env/src"
  fi
  [ -f "$env/src/cases/db.py" ] && [ -f "$env/src/main.py" ] || { echo "no jax-sph v0.1.0 source"; deactivate; return 1; }
  python -c "import jax_sph, jax; print('jax-sph 0.1.0 (jax', jax.__version__ + ') in', '$env')"
  local rc=$?
  deactivate
  return $rc
}

status=0
if [ "$want" = all ] || [ "$want" = pysph ]; then setup_pysph || { echo "PySPH: set-up failed"; status=1; }; fi
if [ "$want" = all ] || [ "$want" = jax-sph ]; then setup_jax_sph || { echo "jax-sph: set-up failed"; status=1; }; fi
exit $status
