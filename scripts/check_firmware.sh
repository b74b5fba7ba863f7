#!/usr/bin/env bash
# Compile the sensor board's firmware for the Mega 2560, in each of its build variants,
# then run each build in simavr and check its frames with the Python wire format.
#
# Installs Debian's arduino-core-avr and arduino-builder (and simavr's libsimavr-dev)
# when they are missing (needs root and apt). Exits 0 when every variant compiles and
# sends what scripts/firmware/check_frames.py expects, non-zero otherwise, and prints
# "SKIP: <why>" and exits 0 only where a tool cannot be installed.
set -euo pipefail
cd "$(dirname "$0")/.."

SKETCH=rig/board/firmware/rig_board/rig_board.ino
FQBN=arduino:avr:mega:cpu=atmega2560
OUT=${FIRMWARE_BUILD_DIR:-build/firmware}

if ! command -v arduino-builder >/dev/null 2>&1; then
    if ! command -v apt-get >/dev/null 2>&1; then
        echo "SKIP: arduino-builder is not installed and apt-get is not available"
        exit 0
    fi
    if [ "$(id -u)" -ne 0 ]; then
        echo "SKIP: arduino-builder is not installed and installing it needs root"
        exit 0
    fi
    echo "installing arduino-core-avr and arduino-builder (Debian packages)..."
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq arduino-core-avr arduino-builder >/dev/null
    APT_UPDATED=1
fi

HARDWARE=()
for dir in /usr/share/arduino-builder /usr/share/arduino/hardware; do
    [ -d "$dir" ] && HARDWARE+=(-hardware "$dir")
done
TOOLS=()
for dir in /usr/share/arduino-builder /usr/share/arduino/hardware/tools; do
    [ -d "$dir" ] && TOOLS+=(-tools "$dir")
done

# the commit the firmware reports in its HELLO (0 outside a git checkout)
HASH=$(git rev-parse --short=8 HEAD 2>/dev/null || echo 0)
# Debian's gcc-avr 5.4 with core 1.8.7 lacks DECIMAL_DIG, which WString.cpp needs
FLAGS="-DDECIMAL_DIG=__DECIMAL_DIG__ -DRIG_BUILD_HASH=0x${HASH}UL -Wall -Wextra"

build() {
    local name=$1 extra=$2
    local dir="$OUT/$name"
    rm -rf "$dir"
    mkdir -p "$dir"
    echo "== $name =="
    arduino-builder -compile -logger=human -warnings=all \
        "${HARDWARE[@]}" "${TOOLS[@]}" \
        -fqbn "$FQBN" -build-path "$(pwd)/$dir" \
        -prefs "compiler.cpp.extra_flags=$FLAGS $extra" \
        -prefs "compiler.c.extra_flags=-DDECIMAL_DIG=__DECIMAL_DIG__" \
        "$SKETCH" >"$dir/build.log" 2>&1 || {
        cat "$dir/build.log"
        echo "FAIL: the firmware ($name) does not compile"
        exit 1
    }
    grep -E "Sketch uses|Global variables use" "$dir/build.log" || true
}

build plain ""
build nau7802 "-DRIG_LOADCELL=1"
build ads1220 "-DRIG_LOADCELL=2"
echo "OK: the firmware compiles for $FQBN (plain, NAU7802, ADS1220)"

# --- run the builds in simavr -------------------------------------------------------
PYTHON=${PYTHON:-.venv/bin/python}
if [ ! -f /usr/include/simavr/sim_avr.h ] && command -v apt-get >/dev/null 2>&1 \
    && [ "$(id -u)" -eq 0 ]; then
    echo "installing simavr's libsimavr-dev (Debian package)..."
    export DEBIAN_FRONTEND=noninteractive
    [ -n "${APT_UPDATED:-}" ] || apt-get update -qq
    apt-get install -y -qq libsimavr-dev >/dev/null || true
fi
if [ ! -f /usr/include/simavr/sim_avr.h ] || ! command -v cc >/dev/null 2>&1; then
    echo "SKIP: simavr run: libsimavr-dev or a C compiler is missing"
    exit 0
fi
if [ ! -x "$PYTHON" ]; then
    echo "SKIP: simavr run: no $PYTHON to check the frames with (run scripts/test.sh)"
    exit 0
fi
cc -O2 -Wall -Wextra -I/usr/include/simavr -o "$OUT/run_firmware" \
    scripts/firmware/run_firmware.c -lsimavr
read -r -a RUN_ARGS <<<"$("$PYTHON" scripts/firmware/check_frames.py - --commands)"
for name in plain nau7802 ads1220; do
    loadcell=""
    [ "$name" = plain ] || loadcell="--loadcell"
    "$OUT/run_firmware" "$OUT/$name/rig_board.ino.elf" "$OUT/$name/uart.bin" "${RUN_ARGS[@]}" \
        >"$OUT/$name/simavr.log" 2>&1 || {
        cat "$OUT/$name/simavr.log"
        echo "FAIL: the firmware ($name) stopped under simavr"
        exit 1
    }
    "$PYTHON" scripts/firmware/check_frames.py "$OUT/$name/uart.bin" $loadcell || {
        echo "FAIL: the firmware ($name) does not send what protocol.py expects"
        exit 1
    }
done
echo "OK: under simavr every build speaks protocol.py's frames at 150 Hz and obeys the host"
