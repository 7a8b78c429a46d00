# Build the embedded example against generated/ only (C99 + libm), in double and in float.
#
#   make                      # bin/embedded_loop and bin/embedded_loop_float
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

SOURCES := $(HERE)/embedded_loop.c $(wildcard $(GEN)/*.c)
HEADERS := $(wildcard $(GEN)/*.h)

.PHONY: all run clean

all: $(OUT)/embedded_loop $(OUT)/embedded_loop_float

$(OUT)/embedded_loop: $(SOURCES) $(HEADERS) | $(OUT)
	$(CC) $(WARNINGS) $(CFLAGS) -I$(GEN) -o $@ $(SOURCES) $(LDFLAGS) $(LDLIBS)

$(OUT)/embedded_loop_float: $(SOURCES) $(HEADERS) | $(OUT)
	$(CC) $(WARNINGS) $(CFLAGS) -DPRM_SINGLE -I$(GEN) -o $@ $(SOURCES) $(LDFLAGS) $(LDLIBS)

$(OUT):
	mkdir -p $@

run: all
	$(OUT)/embedded_loop
	$(OUT)/embedded_loop_float

clean:
	rm -rf $(OUT)
