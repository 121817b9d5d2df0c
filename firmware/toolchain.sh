#!/bin/sh
# Makes sure the firmware's tools are on this machine: avr-gcc and avr-libc, the Arduino AVR core,
# libsimavr for the simulation harness and a host C compiler. Installs the Debian packages of the
# missing ones when run as root with apt-get (only those: asking apt-get for an installed package
# would upgrade it); otherwise names them and exits 1.
set -u
ARDUINO_AVR=${ARDUINO_AVR:-/usr/share/arduino/hardware/arduino/avr}

# The Debian packages of what is missing, or nothing.
missing() {
    if command -v avr-gcc >/dev/null 2>&1 && command -v avr-g++ >/dev/null 2>&1 && command -v avr-gcc-ar >/dev/null 2>&1; then
        echo '#include <avr/io.h>' | avr-gcc -mmcu=atmega328p -E -x c - >/dev/null 2>&1 || echo avr-libc
    else
        echo gcc-avr avr-libc
    fi
    for tool in avr-objcopy avr-size; do
        command -v "$tool" >/dev/null 2>&1 || { echo binutils-avr; break; }
    done
    [ -f "$ARDUINO_AVR/cores/arduino/Arduino.h" ] || echo arduino-core-avr
    if command -v cc >/dev/null 2>&1; then
        echo '#include <simavr/sim_avr.h>' | cc -E -x c - >/dev/null 2>&1 || echo libsimavr-dev
    else
        echo gcc libc6-dev libsimavr-dev
    fi
}

packages=$(missing | tr '\n' ' ' | sed 's/ $//')
[ -z "$packages" ] && exit 0
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null 2>&1; then
    echo "firmware: missing tools, and this is not root on a machine with apt-get: install the Debian" \
         "packages $packages (or their equivalents) and retry" >&2
    exit 1
fi
echo "firmware: installing the missing Debian packages $packages" >&2
if ! { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $packages; } >&2; then
    echo "firmware: apt-get could not install $packages" >&2
    exit 1
fi
still=$(missing | tr '\n' ' ' | sed 's/ $//')
if [ -n "$still" ]; then
    echo "firmware: still missing after apt-get install: $still" >&2
    exit 1
fi
