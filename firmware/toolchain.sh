#!/bin/sh
# Makes sure the firmware's tools are on this machine: avr-gcc and avr-libc, the Arduino AVR core,
# libsimavr for the simulation harness and a host C compiler. Installs what is missing from
# Debian's packages when run as root with apt-get; otherwise names what to install and exits 1.
set -u
ARDUINO_AVR=${ARDUINO_AVR:-/usr/share/arduino/hardware/arduino/avr}
PACKAGES="gcc-avr binutils-avr avr-libc arduino-core-avr libsimavr-dev gcc libc6-dev"

# Prints the first missing piece, or nothing.
missing() {
    for tool in avr-gcc avr-g++ avr-gcc-ar avr-objcopy avr-size cc; do
        command -v "$tool" >/dev/null 2>&1 || { echo "$tool"; return; }
    done
    [ -f "$ARDUINO_AVR/cores/arduino/Arduino.h" ] || { echo "the Arduino AVR core in $ARDUINO_AVR"; return; }
    echo '#include <avr/io.h>' | avr-gcc -mmcu=atmega328p -E -x c - >/dev/null 2>&1 || { echo "avr-libc"; return; }
    echo '#include <simavr/sim_avr.h>' | cc -E -x c - >/dev/null 2>&1 || { echo "the libsimavr headers"; return; }
}

need=$(missing)
[ -z "$need" ] && exit 0
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    echo "firmware: $need is missing and this is not root on a machine with apt-get;" \
         "install the Debian packages $PACKAGES (or their equivalents) and retry" >&2
    exit 1
fi
echo "firmware: $need is missing: installing $PACKAGES" >&2
if ! { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $PACKAGES; } >&2; then
    echo "firmware: apt-get could not install $PACKAGES" >&2
    exit 1
fi
need=$(missing)
if [ -n "$need" ]; then
    echo "firmware: $need is still missing after installing $PACKAGES" >&2
    exit 1
fi
