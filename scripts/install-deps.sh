#!/usr/bin/env bash
# Installs the Debian 12 packages Fulcrum builds and tests with, only those missing, and the
# dashboard's npm packages exactly as package-lock.json has them.
# Idempotent: a second run installs nothing and does not touch the package lists.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  build-essential cmake pkg-config
  ninja-build            # the build's generator: starts a target's compiles before its dependencies link
  libeigen3-dev          # linear algebra
  libboost-dev           # Beast/Asio (server)
  nlohmann-json3-dev     # JSON specs and API
  libsqlite3-dev         # run store
  catch2                 # unit tests
  libbenchmark-dev       # bench/
  libslicot-dev          # Riccati fallback and cross-checks (SB02OD, SB01BD)
  libceres-dev           # grey-box identification (core/identify): bounded least squares, covariance
  liblapack-dev libblas-dev gfortran
  libblas3 liblapack3    # the reference libblas.so.3 / liblapack.so.3 that Ceres' libraries are given (top CMakeLists.txt)
  # Test-only: OpenBLAS, which the suite offers to every program through LD_LIBRARY_PATH to show
  # that it stays out ("the numerics start no threads, OpenBLAS first on the library path").
  # Installing it makes it the libblas.so.3 / liblapack.so.3 alternative (priority 100), as on a
  # student's laptop with numpy; the build does not depend on that choice, so it is left as apt
  # makes it.
  libopenblas0-pthread
  curl                   # an independent HTTP client in the server tests
  clang libclang-rt-14-dev  # libFuzzer and the sanitizers for fuzz/
  chromium               # the dashboard's end-to-end tests (driven by playwright-core)
  gcc-avr avr-libc       # the Arduino pendulum's firmware (drivers/arduino/), for the atmega2560
  simavr libsimavr-dev libelf-dev  # the firmware run on an emulated ATmega2560 in the tests (test-only, GPL-3)
  octave octave-control  # the dashboard's "Copy as MATLAB" snippet is run in GNU Octave in the tests (test-only, GPL-3)
)

# Node.js 18 or newer (Debian 12's is 18.20; playwright-core is pinned to a release that runs on
# it) and npm: the machine's own when new enough, else Debian's.
min_node_major=18
node_major() { node -p 'process.versions.node.split(".")[0]' 2>/dev/null || echo 0; }
old_node=""
if ! command -v node >/dev/null 2>&1; then
  packages+=(nodejs)
elif [ "$(node_major)" -lt "$min_node_major" ]; then
  old_node="$(node --version 2>/dev/null || echo unknown)"
fi
command -v npm >/dev/null 2>&1 || packages+=(npm)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

need_root() {
  if [ "$(id -u)" -ne 0 ]; then
    echo "install-deps: need root to install $1 (run as root or with sudo)" >&2
    exit 1
  fi
}

if [ ${#missing[@]} -eq 0 ] && [ -z "$old_node" ]; then
  echo "install-deps: all ${#packages[@]} packages present"
else
  export DEBIAN_FRONTEND=noninteractive
  if [ ${#missing[@]} -gt 0 ]; then
    echo "install-deps: installing ${missing[*]}"
    need_root "${missing[*]}"
  else
    need_root "Debian's nodejs"
  fi
  apt-get update -q
  [ ${#missing[@]} -eq 0 ] || apt-get install -y -q --no-install-recommends "${missing[@]}"
  if [ -n "$old_node" ]; then
    # Debian's own build by its exact version ("+dfsg"): a third-party repository pinned
    # above Debian's may offer its old Node as the candidate.
    debian_node="$(apt-cache madison nodejs | awk -F'|' '$2 ~ /dfsg/ { gsub(/ /, "", $2); print $2; exit }')"
    if [ -z "$debian_node" ]; then
      echo "install-deps: node $old_node is older than $min_node_major and apt knows no Debian nodejs" >&2
      exit 1
    fi
    echo "install-deps: node $old_node is older than $min_node_major: installing Debian's nodejs $debian_node"
    apt-get install -y -q --no-install-recommends --allow-downgrades "nodejs=$debian_node"
    # A third-party nodejs that bundled npm takes it along when replaced.
    command -v npm >/dev/null 2>&1 || apt-get install -y -q --no-install-recommends npm
    hash -r
  fi
fi

if [ "$(node_major)" -lt "$min_node_major" ]; then
  echo "install-deps: $(command -v node) is $(node --version 2>/dev/null), older than $min_node_major;" \
       "put Debian's /usr/bin/node first in PATH" >&2
  exit 1
fi

# The dashboard's JavaScript packages, exactly as package-lock.json has them, when
# node_modules is missing, older than the lockfile, or holds another version of a package
# (a checkout of an older lockfile keeps a new mtime but changes versions).
node_modules_current() {
  [ -f node_modules/.package-lock.json ] || return 1
  [ ! package-lock.json -nt node_modules/.package-lock.json ] || return 1
  node -e '
    const fs = require("fs");
    const lock = JSON.parse(fs.readFileSync("package-lock.json", "utf8"));
    for (const [dir, entry] of Object.entries(lock.packages || {})) {
      if (!dir || entry.link) continue;
      let installed = null;
      try { installed = JSON.parse(fs.readFileSync(dir + "/package.json", "utf8")).version; }
      catch (e) { console.log(`install-deps: ${dir}: ${e.code || e.message}`); }
      if (installed !== entry.version) process.exit(1);
    }'
}
if ! node_modules_current; then
  echo "install-deps: npm ci"
  npm ci --no-audit --no-fund
fi
