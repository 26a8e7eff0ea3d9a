# Shared set-up for the scripts: a cargo target directory outside the clone (reused across
# clones and CI runs) and the toolchain pieces a fresh machine lacks.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/flyknot/target}"
mkdir -p "$CARGO_TARGET_DIR"
if ! rustup target list --installed 2>/dev/null | grep -qx wasm32-unknown-unknown; then
  echo "== installing the wasm32 target"
  rustup target add wasm32-unknown-unknown
fi
for c in rustfmt clippy; do
  if ! rustup component list --installed 2>/dev/null | grep -q "^$c"; then
    rustup component add "$c"
  fi
done
