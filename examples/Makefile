# Build the embedded examples against generated/ only (C99 + libm), in double and in float:
# embedded_loop (kinematics and dynamics per tick) and control_loop (the controller at 10 kHz).
#
#   make                      # bin/<program> and bin/<program>_float
#   make OUT=/tmp/x           # build somewhere else
#   make CC=clang CFLAGS=-Os  # another compiler / optimisation (the warning flags stay)
#   make run                  # build and run both
#
# Every generated/*.c is compiled, so new generated sources are picked up automatically.

HERE := $(patsubst %/,%,$(dir $(lastword $(MAKEFILE_LIST))))
GEN := $(HERE)/../generated
OUT ?= bin

ifeq ($(origin CC),default)
CC = gcc
endif
CFLAGS ?= -O2
WARNINGS ?= -std=c99 -Wall -Wextra -Werror -pedantic
LDLIBS ?= -lm

PROGRAMS := embedded_loop control_loop
LIBRARY := $(wildcard $(GEN)/*.c)
HEADERS := $(wildcard $(GEN)/*.h)

.PHONY: all run clean

all: $(foreach p,$(PROGRAMS),$(OUT)/$(p) $(OUT)/$(p)_float)

$(OUT)/%_float: $(HERE)/%.c $(LIBRARY) $(HEADERS) | $(OUT)
	$(CC) $(WARNINGS) $(CFLAGS) -DPRM_SINGLE -I$(GEN) -o $@ $< $(LIBRARY) $(LDFLAGS) $(LDLIBS)

$(OUT)/%: $(HERE)/%.c $(LIBRARY) $(HEADERS) | $(OUT)
	$(CC) $(WARNINGS) $(CFLAGS) -I$(GEN) -o $@ $< $(LIBRARY) $(LDFLAGS) $(LDLIBS)

$(OUT):
	mkdir -p $@

run: all
	$(foreach p,$(PROGRAMS),$(OUT)/$(p) && $(OUT)/$(p)_float &&) true

clean:
	rm -rf $(OUT)
