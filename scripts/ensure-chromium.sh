#!/usr/bin/env bash
# Make sure Debian's Chromium is installed, for the dashboard's browser tests
# (tests/frontend drives it with Playwright; Playwright's own browser download does not work
# here). Does nothing when /usr/bin/chromium is there; otherwise installs Debian's `chromium`
# package (run as root, as CI and developers here do).
set -euo pipefail

if [ -x /usr/bin/chromium ]; then
    exit 0
fi
echo "ensure-chromium: installing Chromium from Debian's packages" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends chromium >/dev/null
