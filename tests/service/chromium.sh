#!/bin/sh
# Makes sure the browser of the service page's test (tests/service/test_page.py) is on this
# machine: Debian's chromium, which Playwright drives (it downloads no browser of its own). Installs
# the package when it is missing and this is root with apt-get (only then: asking apt-get for an
# installed package would upgrade it); otherwise names it and exits 1.
set -u
CHROMIUM=${VLCPOSE_CHROMIUM:-/usr/bin/chromium}
[ -x "$CHROMIUM" ] && exit 0
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    echo "browser test: $CHROMIUM is missing, and this is not root on a machine with apt-get: install" \
         "Debian's chromium (or set VLCPOSE_CHROMIUM to a Chromium) and retry" >&2
    exit 1
fi
echo "browser test: installing Debian's chromium" >&2
if ! { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q chromium; } >&2; then
    echo "browser test: apt-get could not install chromium" >&2
    exit 1
fi
[ -x "$CHROMIUM" ] || { echo "browser test: still no $CHROMIUM after apt-get install" >&2; exit 1; }
