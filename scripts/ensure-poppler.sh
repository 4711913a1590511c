#!/usr/bin/env bash
# Make sure poppler's command-line tools (pdftotext, pdftoppm, pdfinfo) are installed, for the
# report tests (tests/backend/test_reports.py reads the PDFs' text and renders their pages).
# Does nothing when they are there; otherwise installs Debian's `poppler-utils` package (run as
# root, as CI and developers here do).
set -euo pipefail

if command -v pdftotext >/dev/null && command -v pdftoppm >/dev/null \
    && command -v pdfinfo >/dev/null; then
    exit 0
fi
echo "ensure-poppler: installing poppler-utils from Debian's packages" >&2
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq --no-install-recommends poppler-utils >/dev/null
