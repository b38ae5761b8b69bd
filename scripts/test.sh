#!/usr/bin/env bash
# Installs what the tests need on a fresh machine, then runs them. This is the test command
# of the README and of .ci/run. Tests that need an outside tool (libgsf through gsfpy,
# headless Chromium, a Vulkan adapter, pykmall) skip with a notice where it is missing, and fail instead when their
# MRUALIGN_REQUIRE_* variable is set, as it is here where the tool could be installed.
set -euo pipefail
cd "$(dirname "$0")/.."

# The GPU engine's tests run on Mesa's lavapipe where there is no GPU.
if [ "$(id -u)" = 0 ] && ! dpkg -s mesa-vulkan-drivers >/dev/null 2>&1; then
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq mesa-vulkan-drivers >/dev/null) ||
        echo "notice: mesa-vulkan-drivers could not be installed; the GPU tests will skip" >&2
fi
if dpkg -s mesa-vulkan-drivers >/dev/null 2>&1; then
    export MRUALIGN_REQUIRE_GPU=1
fi

# libgsf, through gsfpy, must read every GSF file mrualign writes.
if python3 -m pip install -q gsfpy >/dev/null 2>&1 || python3 -c "import gsfpy" 2>/dev/null; then
    export MRUALIGN_REQUIRE_GSFPY=1
else
    echo "notice: gsfpy could not be installed; the libgsf checks will skip" >&2
fi

# pykmall, an independent .kmall reader, must read every .kmall file mrualign writes.
if python3 -m pip install -q pykmall >/dev/null 2>&1 || python3 -c "import KMALL" 2>/dev/null; then
    export MRUALIGN_REQUIRE_PYKMALL=1
else
    echo "notice: pykmall could not be installed; the .kmall reading check will skip" >&2
fi

# The report is opened in Debian's headless Chromium (the figures' font is built in).
if [ "$(id -u)" = 0 ] && ! command -v chromium >/dev/null 2>&1; then
    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null) ||
        echo "notice: chromium could not be installed; the browser check will skip" >&2
fi
if command -v chromium >/dev/null 2>&1; then
    export MRUALIGN_REQUIRE_CHROMIUM=1
fi

cargo test --release --workspace --exclude mrualign-benches
