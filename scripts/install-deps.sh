#!/usr/bin/env bash
# Installs the Debian 12 packages Fulcrum builds and tests with, only those missing.
# Idempotent: a second run installs nothing and does not touch the package lists.
set -euo pipefail
cd "$(dirname "$0")/.."

packages=(
  build-essential cmake pkg-config
  libeigen3-dev          # linear algebra
  libboost-dev           # Beast/Asio (server)
  nlohmann-json3-dev     # JSON specs and API
  libsqlite3-dev         # run store
  catch2                 # unit tests
  libbenchmark-dev       # bench/
  libslicot-dev          # Riccati fallback and cross-checks (SB02OD, SB01BD)
  liblapack-dev libblas-dev gfortran
  curl                   # an independent HTTP client in the server tests
  clang libclang-rt-14-dev  # libFuzzer and the sanitizers for fuzz/
  chromium               # the dashboard's end-to-end tests (driven by playwright-core)
)
# Node.js and npm: the machine's own when it has them (a newer Node than Debian's is fine),
# else Debian's packages.
command -v node >/dev/null 2>&1 || packages+=(nodejs)
command -v npm >/dev/null 2>&1 || packages+=(npm)

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

# The dashboard's JavaScript packages, exactly as package-lock.json has them, when
# node_modules is missing or older than the lockfile.
npm_ci() {
  if [ ! -f node_modules/.package-lock.json ] || [ package-lock.json -nt node_modules/.package-lock.json ]; then
    echo "install-deps: npm ci"
    npm ci --no-audit --no-fund
  fi
}

if [ ${#missing[@]} -eq 0 ]; then
  echo "install-deps: all ${#packages[@]} packages present"
  npm_ci
  exit 0
fi

echo "install-deps: installing ${missing[*]}"
if [ "$(id -u)" -ne 0 ]; then
  echo "install-deps: need root to install packages (run as root or with sudo)" >&2
  exit 1
fi
export DEBIAN_FRONTEND=noninteractive
apt-get update -q
apt-get install -y -q --no-install-recommends "${missing[@]}"
npm_ci
