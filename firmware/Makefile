# Firmware of the APF-nav robot: Arduino Mega 2560 (atmega2560 @ 16 MHz).
#
#   make -C firmware          build firmware/build/apfnav_mega.elf (+ .hex)
#   make -C firmware test     host-compiled protocol test vs test-vectors.json
#   make -C firmware sim      build the simavr runner firmware/build/apfnav-sim (and the
#                             stall build of tests/firmware.rs, build-stall-mission/)
#   make -C firmware hil      hardware-in-the-loop test (runner + serial-io)
#   make -C firmware upload PORT=/dev/ttyACM0   flash a real board (avrdude)
#
# Plain avr-gcc build of the Debian arduino-core-avr sources, no IDE needed.
# Debian 12: apt-get install gcc-avr avr-libc arduino-core-avr simavr \
#            libsimavr-dev libsimavrparts1   (avrdude for uploading)

ARDUINO_DIR ?= /usr/share/arduino/hardware/arduino/avr
CORE_DIR    := $(ARDUINO_DIR)/cores/arduino
VARIANT_DIR := $(ARDUINO_DIR)/variants/mega
SKETCH      := apfnav_mega
SKETCH_DIR  := $(SKETCH)
BUILD       := build
REPO        := $(abspath ..)

MCU   := atmega2560
F_CPU := 16000000L
CC    := avr-gcc
CXX   := avr-g++
OBJCOPY := avr-objcopy
SIZE  := avr-size

# SERIAL_TX_BUFFER_SIZE=128: a whole Telemetry frame (90 bytes with 13 periods, 102 at
# most) fits, so Serial.write() never blocks (protocol.md section 1).
DEFS  := -mmcu=$(MCU) -DF_CPU=$(F_CPU) -DARDUINO=10819 -DARDUINO_AVR_MEGA2560 \
         -DARDUINO_ARCH_AVR -DSERIAL_TX_BUFFER_SIZE=128 $(EXTRA_DEFS)
INCS  := -I$(CORE_DIR) -I$(VARIANT_DIR) -I$(SKETCH_DIR)
OPT   := -Os -ffunction-sections -fdata-sections -Wall
CFLAGS   := $(DEFS) $(INCS) $(OPT) -std=gnu11
# gcc-avr 5.4 lacks DECIMAL_DIG in C++ mode, which the core's headers use.
CXXFLAGS := $(DEFS) $(INCS) $(OPT) -std=gnu++11 -fno-exceptions -fno-threadsafe-statics \
            -DDECIMAL_DIG=__DECIMAL_DIG__
LDFLAGS  := -mmcu=$(MCU) -Os -Wl,--gc-sections

CORE_C   := $(wildcard $(CORE_DIR)/*.c)
CORE_CXX := $(wildcard $(CORE_DIR)/*.cpp)
CORE_S   := $(wildcard $(CORE_DIR)/*.S)
CORE_OBJ := $(patsubst $(CORE_DIR)/%,$(BUILD)/core/%.o,$(CORE_C) $(CORE_CXX) $(CORE_S))
SK_C     := $(wildcard $(SKETCH_DIR)/*.c)
SK_CXX   := $(wildcard $(SKETCH_DIR)/*.cpp)
SK_OBJ   := $(patsubst $(SKETCH_DIR)/%,$(BUILD)/sketch/%.o,$(SK_C) $(SK_CXX)) $(BUILD)/sketch/$(SKETCH).ino.o
SK_HDR   := $(wildcard $(SKETCH_DIR)/*.h)

ELF := $(BUILD)/$(SKETCH).elf
HEX := $(BUILD)/$(SKETCH).hex

.PHONY: all firmware test sim hil stall-test stall-mission-firmware clean upload
all: firmware
firmware: $(ELF) $(HEX)

$(BUILD)/core/%.c.o: $(CORE_DIR)/%.c
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -c $< -o $@
$(BUILD)/core/%.cpp.o: $(CORE_DIR)/%.cpp
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS) -c $< -o $@
$(BUILD)/core/%.S.o: $(CORE_DIR)/%.S
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -x assembler-with-cpp -c $< -o $@
$(BUILD)/core.a: $(CORE_OBJ)
	rm -f $@ && avr-ar rcs $@ $^

$(BUILD)/sketch/%.c.o: $(SKETCH_DIR)/%.c $(SK_HDR)
	@mkdir -p $(@D)
	$(CC) $(CFLAGS) -Wextra -c $< -o $@
$(BUILD)/sketch/%.cpp.o: $(SKETCH_DIR)/%.cpp $(SK_HDR)
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS) -Wextra -c $< -o $@
# The .ino is C++; it includes Arduino.h and declares before use itself, so
# the IDE's prototype generation is not needed.
$(BUILD)/sketch/$(SKETCH).ino.o: $(SKETCH_DIR)/$(SKETCH).ino $(SK_HDR)
	@mkdir -p $(@D)
	$(CXX) $(CXXFLAGS) -Wextra -x c++ -c $< -o $@

$(ELF): $(SK_OBJ) $(BUILD)/core.a
	$(CC) $(LDFLAGS) -o $@ $(SK_OBJ) $(BUILD)/core.a -lm
	$(SIZE) -C --mcu=$(MCU) $@ 2>/dev/null || $(SIZE) $@
$(HEX): $(ELF)
	$(OBJCOPY) -O ihex -R .eeprom $< $@

upload: $(HEX)
	avrdude -p $(MCU) -c wiring -P $(PORT) -b 115200 -D -U flash:w:$(HEX):i

# ---------------------------------------------------------------- host test
HOSTCC ?= gcc
VECTORS := $(REPO)/contracts/link-protocol/test-vectors.json
$(BUILD)/test/test_vectors.h: $(VECTORS) test/gen_vectors.py
	@mkdir -p $(@D)
	python3 test/gen_vectors.py $(VECTORS) $@
$(BUILD)/test/protocol_test: test/protocol_test.c $(SKETCH_DIR)/protocol.c $(SKETCH_DIR)/protocol.h $(BUILD)/test/test_vectors.h
	$(HOSTCC) -std=c99 -Wall -Wextra -Werror -O1 -I$(SKETCH_DIR) -I$(BUILD)/test -o $@ test/protocol_test.c $(SKETCH_DIR)/protocol.c
test: $(BUILD)/test/protocol_test
	$(BUILD)/test/protocol_test

# ---------------------------------------------------------------- simavr runner
SIM := $(BUILD)/apfnav-sim
$(SIM): sim/apfnav_sim.c $(SKETCH_DIR)/protocol.c $(SKETCH_DIR)/protocol.h $(SKETCH_DIR)/config.h
	@mkdir -p $(@D)
	$(HOSTCC) -std=gnu99 -Wall -Wextra -O2 -I/usr/include/simavr -I$(SKETCH_DIR) -o $@ \
	    sim/apfnav_sim.c $(SKETCH_DIR)/protocol.c -lsimavrparts -lsimavr -lutil -lpthread -lm
sim: $(SIM) $(ELF) stall-mission-firmware

hil: sim
	test/hil.sh

# The hardware watchdog: a test build whose loop hangs at cycle 6 (motors on),
# run in the simavr runner; test/stall.sh checks the reset and the motors.
STALL_BUILD := build-stall
stall-test: $(SIM)
	$(MAKE) BUILD=$(STALL_BUILD) EXTRA_DEFS=-DTEST_STALL_AT_CYCLE=6 firmware
	test/stall.sh $(SIM) $(STALL_BUILD)/$(SKETCH).elf

# The same hang at cycle 20, in a mission: tests/firmware.rs runs it with serial-io and the
# whole pipeline (the watchdog's reset is a reset mid-run: the run ends as a fault, stopped).
STALL_MISSION_BUILD := build-stall-mission
stall-mission-firmware:
	$(MAKE) BUILD=$(STALL_MISSION_BUILD) EXTRA_DEFS=-DTEST_STALL_AT_CYCLE=20 firmware

clean:
	rm -rf $(BUILD) $(STALL_BUILD) $(STALL_MISSION_BUILD)
