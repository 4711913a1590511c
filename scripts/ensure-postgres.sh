#!/usr/bin/env bash
# Make sure PostgreSQL's server binaries are installed, for the storage tests' throw-away
# server (tests/storage/conftest.py starts and stops it). Does nothing when they are there;
# otherwise installs Debian's `postgresql` package (run as root, as CI and developers here do).
set -euo pipefail

if compgen -G "/usr/lib/postgresql/*/bin/initdb" >/dev/null || command -v initdb >/dev/null; then
    exit 0
fi
echo "ensure-postgres: installing PostgreSQL from Debian's packages" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends postgresql >/dev/null
