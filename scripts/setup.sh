#!/usr/bin/env bash
# One-time set-up used by `make demo` and `make test`: Debian packages for a
# headless machine (when root), the virtual environment and the Python packages.
# Re-running is cheap: the venv is rebuilt only when pyproject.toml changes.
set -euo pipefail
cd "$(dirname "$0")/.."

VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3.11}
command -v "$PYTHON" >/dev/null 2>&1 || PYTHON=python3

# Debian packages a headless machine needs: a virtual X server for PsychoPy
# windows, EGL + Mesa for offscreen OpenGL, JACK for PsychoPy's ptb keyboard.
# chromium: the headless browser of the online session's tests and benchmark (docs/online.md).
DEB_PACKAGES=(xvfb xauth libegl1 libegl-mesa0 libgl1-mesa-dri libglu1-mesa libjack-jackd2-0 libxcb-cursor0 fonts-dejavu-core chromium)

# For the tests only (`make test` sets VRC_SETUP_TESTS=1): Debian's caddy, the HTTPS reverse
# proxy of tests/test_online_https.py (docs/online.md), and certutil (libnss3-tools) to trust
# caddy's local CA in the test browser's NSS database. A demo does not need them.
if [ "${VRC_SETUP_TESTS:-0}" = "1" ]; then
  DEB_PACKAGES+=(caddy libnss3-tools)
fi

missing=()
if command -v dpkg-query >/dev/null 2>&1; then
  for p in "${DEB_PACKAGES[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
fi
if [ ${#missing[@]} -gt 0 ]; then
  if [ "$(id -u)" = "0" ]; then
    echo "setup: installing Debian packages: ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
  else
    echo "setup: these Debian packages are missing and I am not root, so I cannot install them:" >&2
    echo "    ${missing[*]}" >&2
    echo "  install them with:  sudo apt-get install ${missing[*]}" >&2
    echo "  (continuing: the parts that need them - windows under Xvfb, offscreen OpenGL - will fail)" >&2
  fi
fi

# The online session's web libraries (jsPsych 8 and its plugins, pinned in package-lock.json),
# installed again only when the lock file changes.
if [ -f package-lock.json ]; then
  npm_want=$(sha256sum package-lock.json | cut -c1-16)
  if [ ! -f node_modules/.vrc-installed ] || [ "$(cat node_modules/.vrc-installed)" != "$npm_want" ]; then
    if command -v npm >/dev/null 2>&1; then
      echo "setup: installing the online session's web libraries (npm ci)"
      npm ci --no-audit --no-fund --loglevel=error
      echo "$npm_want" > node_modules/.vrc-installed
    else
      echo "setup: npm is missing, so \`vrc online build\` cannot bundle jsPsych (install nodejs and npm)" >&2
    fi
  fi
fi

# The project's own modules as bytecode: every `vrc` process (the tests start a few hundred)
# would otherwise compile them again where PYTHONDONTWRITEBYTECODE is set; up-to-date files
# are skipped, and a stale file is only ignored (Python checks each source's time and size).
compile_sources() {
  "$VENV/bin/python" -m compileall -q -j 0 vrc formats stimuli experiment analysis >/dev/null || true
}

stamp="$VENV/.vrc-installed"
want=$(sha256sum pyproject.toml | cut -c1-16)
if [ -f "$stamp" ] && [ "$(cat "$stamp")" = "$want" ]; then
  compile_sources
  exit 0
fi
if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating virtual environment $VENV"
  "$PYTHON" -m venv "$VENV"
fi
echo "setup: installing Python packages (first time: a few minutes)"
"$VENV/bin/python" -m pip install -q --upgrade pip
"$VENV/bin/python" -m pip install -q -e ".[session,test]"
echo "$want" > "$stamp"
compile_sources
