# Shared set-up for the scripts: a cargo target directory outside the clone (reused across
# clones and CI runs) and the toolchain pieces a fresh machine lacks.
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/flyknot/target}"
# rust-toolchain.toml names 1.95.0. A machine whose one toolchain is `stable` at 1.95.0 (and
# whose rustup may not download) gets that toolchain under the pinned name too.
pinned=$(sed -n 's/^channel = "\(.*\)"/\1/p' rust-toolchain.toml)
if ! rustup toolchain list 2>/dev/null | grep -q "^$pinned"; then
  if rustc +stable --version 2>/dev/null | grep -q "^rustc $pinned "; then
    echo "== using the stable toolchain (rustc $pinned) as $pinned"
    host=$(rustc +stable -vV | sed -n 's/^host: //p')
    toolchains="${RUSTUP_HOME:-$HOME/.rustup}/toolchains"
    ln -sfn "stable-$host" "$toolchains/$pinned-$host"
  else
    # No way to the pinned toolchain here: build with the machine's own rather than not at all.
    echo "== warning: toolchain $pinned is not installed; using stable ($(rustc +stable --version 2>/dev/null))"
    export RUSTUP_TOOLCHAIN=stable
  fi
fi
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

# Installs the Debian packages among "$@" that are missing (e.g. Mesa's software Vulkan for
# the editor's rendering tests, Chromium for the browser test).
apt_need() {
  local missing=()
  for p in "$@"; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "== installing ${missing[*]}"
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}"
  fi
}
