#!/usr/bin/env bash
# README command 2 (and what .ci/run calls): install what the tests need, lint, run every test.
set -euo pipefail
cd "$(dirname "$0")/.."
export PIP_DISABLE_PIP_VERSION_CHECK=1
# espeak-ng speaks the simulated participants' utterances into the real ASR (Debian package).
if ! command -v espeak-ng >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ]; then
        apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq espeak-ng >/dev/null
    else
        sudo apt-get update -qq && sudo DEBIAN_FRONTEND=noninteractive apt-get install -y -qq espeak-ng >/dev/null
    fi
fi
# A non-editable install: the CLI tests run the installed `exorun` from other directories.
python3 -m pip install --quiet ".[test,embedding]"
python3 -m ruff check .
# pytest exits 5 when it collects no tests; with `set -e` that fails the run, as it should.
python3 -m pytest -q "$@"
