# Sourced by the comparison scripts beside it (benches/*/compare.sh).
#
#   bench_setup NAME PIP_SPEC...
#
# makes (or reuses) the venv $VENV, by default target/NAME-venv, installs the pinned packages
# into it and builds assrsim's `dry_rod` example in release. It sets $root (the repository),
# $venv and $bin (the example's binary).
bench_setup() {
  local name="$1"
  shift
  root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
  venv="${VENV:-$root/target/$name-venv}"
  if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
  fi
  "$venv/bin/python" -m pip install --quiet "$@"
  cargo build --quiet --release -p assrsim --example dry_rod --manifest-path "$root/Cargo.toml"
  bin="$root/target/release/examples/dry_rod"
}
