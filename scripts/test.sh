#!/usr/bin/env bash
# Installs what the tests need on a fresh machine (as root, where packages are missing), then
# runs the tests. This is the test command of the README and of .ci/run.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo test --release
