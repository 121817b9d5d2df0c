# The transmitter firmware for an Arduino Uno (ATmega328P, 16 MHz), built with the Arduino AVR core
# from Debian's packages the way the Arduino IDE builds it (firmware/README.md), and the simavr
# harness its test runs it in. Included by the top-level Makefile; run from the repository root.
#
#   make firmware                 the sketch: ELF, HEX, flash and RAM use
#   make firmware-test            runs it in simavr and checks the LED pin (tests/vlc/test_firmware.py)
#   make firmware SKETCH=x.ino FIRMWARE_BUILD=dir   another copy of the sketch, into dir

ARDUINO_AVR ?= /usr/share/arduino/hardware/arduino/avr
SKETCH ?= firmware/arduino/vlcpose_tx/vlcpose_tx.ino
FIRMWARE_BUILD ?= build/firmware/vlcpose_tx
# Every sketch links against one build of the core: it depends only on the board.
CORE_BUILD := build/firmware/core
PIN_TRACE := build/firmware/pin_trace

# The Uno's build settings and the compiler flags of the core's platform.txt.
BOARD := -mmcu=atmega328p -DF_CPU=16000000L -DARDUINO=10819 -DARDUINO_AVR_UNO -DARDUINO_ARCH_AVR \
	-I$(ARDUINO_AVR)/cores/arduino -I$(ARDUINO_AVR)/variants/standard
AVR_COMMON := -g -Os -ffunction-sections -fdata-sections -flto $(BOARD)
AVR_CFLAGS := -std=gnu11 -fno-fat-lto-objects $(AVR_COMMON)
AVR_CXXFLAGS := -std=gnu++11 -fno-exceptions -fno-threadsafe-statics $(AVR_COMMON)
# Ours build with every warning an error; the core as the IDE builds it (platform.txt's -fpermissive
# and -Wno-error=narrowing, which would let a narrowed vertex through, stay out of the sketch).
STRICT := -Wall -Wextra -Werror
# Usable flash under the Uno's bootloader (boards.txt), and the IDE's low-memory line: 3/4 of the
# 2 KiB, the rest for the stack.
FLASH_LIMIT := 32256
RAM_LIMIT := 1536

CORE_DIR := $(ARDUINO_AVR)/cores/arduino
CORE_SOURCES := $(wildcard $(CORE_DIR)/*.c $(CORE_DIR)/*.cpp $(CORE_DIR)/*.S)
CORE_OBJECTS := $(patsubst $(CORE_DIR)/%,$(CORE_BUILD)/%.o,$(CORE_SOURCES))
ELF := $(FIRMWARE_BUILD)/$(basename $(notdir $(SKETCH))).elf

.PHONY: firmware firmware-build firmware-test firmware-toolchain

firmware-toolchain:
	@firmware/toolchain.sh

# The core's sources are listed when make reads this file, so the build runs in a second make once
# the toolchain is there.
firmware: firmware-toolchain
	@$(MAKE) --no-print-directory firmware-build SKETCH=$(SKETCH) FIRMWARE_BUILD=$(FIRMWARE_BUILD)

firmware-build: $(ELF:.elf=.hex)
	@avr-size $(ELF) | awk -v flash_limit=$(FLASH_LIMIT) -v ram_limit=$(RAM_LIMIT) -v elf=$(ELF) ' \
	    NR == 2 { flash = $$1 + $$2; ram = $$2 + $$3; \
	      printf "%s: flash %d of %d bytes (%.1f %%), RAM %d of 2048 bytes (%.1f %%) before the stack\n", \
	             elf, flash, flash_limit, 100 * flash / flash_limit, ram, 100 * ram / 2048; \
	      if (flash > flash_limit || ram > ram_limit) { \
	        printf "firmware: over the limit (flash %d, RAM %d bytes)\n", flash_limit, ram_limit; exit 1 } }'

# The tests build sketches in parallel (make test's workers), each against the one core: each
# file of the core is written under a name of its own and renamed into place, so that a build
# never links a core another is halfway through writing (seen on a fresh clone: core.a missing).
$(CORE_BUILD)/%.c.o: $(CORE_DIR)/%.c
	@mkdir -p $(@D)
	avr-gcc -c $(AVR_CFLAGS) $< -o $@.$$$$ && mv -f $@.$$$$ $@
# Debian's gcc-avr 5.4 defines DECIMAL_DIG for C99 only, not yet for C++11 as the GCC the core
# expects does: WString.cpp needs it.
$(CORE_BUILD)/%.cpp.o: $(CORE_DIR)/%.cpp
	@mkdir -p $(@D)
	avr-g++ -c $(AVR_CXXFLAGS) -fpermissive -DDECIMAL_DIG=__DECIMAL_DIG__ $< -o $@.$$$$ && mv -f $@.$$$$ $@
$(CORE_BUILD)/%.S.o: $(CORE_DIR)/%.S
	@mkdir -p $(@D)
	avr-gcc -c -x assembler-with-cpp -flto $(AVR_COMMON) $< -o $@.$$$$ && mv -f $@.$$$$ $@
$(CORE_BUILD)/core.a: $(CORE_OBJECTS)
	avr-gcc-ar rcs $@.$$$$ $^ && mv -f $@.$$$$ $@

# What the Arduino builder makes of a sketch: Arduino.h first, then the sketch as written.
$(FIRMWARE_BUILD)/sketch.cpp: $(SKETCH)
	@mkdir -p $(@D)
	{ echo '#include <Arduino.h>'; echo '#line 1 "$(abspath $(SKETCH))"'; cat $<; } > $@
$(FIRMWARE_BUILD)/sketch.o: $(FIRMWARE_BUILD)/sketch.cpp firmware/vlc_frame.h
	avr-g++ -c $(AVR_CXXFLAGS) $(STRICT) -Ifirmware $< -o $@
$(FIRMWARE_BUILD)/vlc_frame.o: firmware/vlc_frame.c firmware/vlc_frame.h
	@mkdir -p $(@D)
	avr-gcc -c $(AVR_CFLAGS) $(STRICT) $< -o $@
$(ELF): $(FIRMWARE_BUILD)/sketch.o $(FIRMWARE_BUILD)/vlc_frame.o $(CORE_BUILD)/core.a
	avr-gcc $(STRICT) -Os -g -flto -fuse-linker-plugin -Wl,--gc-sections -mmcu=atmega328p -o $@ $^ -lm
%.hex: %.elf
	avr-objcopy -O ihex -R .eeprom $< $@

$(PIN_TRACE): firmware/simavr/pin_trace.c
	@mkdir -p $(@D)
	cc -std=c99 $(STRICT) -O2 $< -o $@ -lsimavr

# -s: the test prints the measured chip rate, jitter, flash and RAM at each rate.
firmware-test: firmware $(STAMP)
	@$(MAKE) --no-print-directory $(PIN_TRACE)
	$(BIN)/python -m pytest -q -s tests/vlc/test_firmware.py
