# Build the embedded examples against the model's C only (C99 + libm), in double and in float:
# embedded_loop (kinematics and dynamics per tick) and control_loop (the controller at 10 kHz).
#
#   make                      # bin/<program> and bin/<program>_float
#   make OUT=/tmp/x           # build somewhere else
#   make CC=clang CFLAGS=-Os  # another compiler / optimisation (the warning flags stay)
#   make run                  # build and run both
#   make KIT=DIR              # against a folder written by `prm-sync export DIR [--config F]`
#
# The model's C is the emitted part (GEN, generated/) and the hand-written part (CSRC,
# runtime/c/); every .c of both is compiled. GEN=DIR builds against another generation, and
# KIT=DIR (the same as GEN=DIR CSRC=DIR) against a folder written by `prm-sync export DIR`
# (its main.c left out): that is how to build them outside the repository (after
# `prm-sync examples DIR`), and for any robot (export --config its_config.toml). When the
# folder holds prm_params.h, the programs take the configuration's scenario from it
# (-DPRM_EXAMPLE_PARAMS); without, the built-in 2RPU-2SPR's written in them.

HERE := $(patsubst %/,%,$(dir $(lastword $(MAKEFILE_LIST))))
ifneq ($(KIT),)
GEN ?= $(KIT)
CSRC ?= $(KIT)
endif
GEN ?= $(HERE)/../generated
CSRC ?= $(HERE)/../runtime/c
OUT ?= bin

ifeq ($(filter clean,$(MAKECMDGOALS)),)
ifeq ($(wildcard $(GEN)/prm_config.h),)
$(error GEN=$(GEN) holds no prm_config.h: outside the repository, write the model's C with `prm-sync export DIR` (--config FILE for another robot) and build with make KIT=DIR)
endif
endif

ifeq ($(origin CC),default)
CC = gcc
endif
CFLAGS ?= -O2
WARNINGS ?= -std=c99 -Wall -Wextra -Werror -pedantic
LDLIBS ?= -lm

PROGRAMS := embedded_loop control_loop
LIBRARY := $(sort $(filter-out %/main.c,$(wildcard $(GEN)/*.c $(CSRC)/*.c)))  # a kit's main.c is not
HEADERS := $(wildcard $(GEN)/*.h $(CSRC)/*.h)
INCLUDES := -I$(GEN) -I$(CSRC)
# the configuration's scenario, when the folder has one (a kit of `prm-sync export`)
PARAMS := $(if $(wildcard $(GEN)/prm_params.h $(CSRC)/prm_params.h),-DPRM_EXAMPLE_PARAMS)

.PHONY: all run clean

all: $(foreach p,$(PROGRAMS),$(OUT)/$(p) $(OUT)/$(p)_float)

# The model's C compiled once per precision (obj/, obj_float/), shared by both programs.
OBJECTS := $(addprefix $(OUT)/obj/,$(notdir $(LIBRARY:.c=.o)))
OBJECTS_FLOAT := $(addprefix $(OUT)/obj_float/,$(notdir $(LIBRARY:.c=.o)))
define object
$(OUT)/obj/$(notdir $(1:.c=.o)): $(1) $(HEADERS) | $(OUT)/obj
	$$(CC) $$(WARNINGS) $$(CFLAGS) $$(INCLUDES) -c -o $$@ $$<
$(OUT)/obj_float/$(notdir $(1:.c=.o)): $(1) $(HEADERS) | $(OUT)/obj_float
	$$(CC) $$(WARNINGS) $$(CFLAGS) -DPRM_SINGLE $$(INCLUDES) -c -o $$@ $$<
endef
$(foreach src,$(LIBRARY),$(eval $(call object,$(src))))

$(OUT)/%_float: $(HERE)/%.c $(OBJECTS_FLOAT) $(HEADERS) | $(OUT)
	$(CC) $(WARNINGS) $(CFLAGS) -DPRM_SINGLE $(PARAMS) $(INCLUDES) -o $@ $< $(OBJECTS_FLOAT) $(LDFLAGS) $(LDLIBS)

$(OUT)/%: $(HERE)/%.c $(OBJECTS) $(HEADERS) | $(OUT)
	$(CC) $(WARNINGS) $(CFLAGS) $(PARAMS) $(INCLUDES) -o $@ $< $(OBJECTS) $(LDFLAGS) $(LDLIBS)

$(OUT) $(OUT)/obj $(OUT)/obj_float:
	mkdir -p $@

run: all
	$(foreach p,$(PROGRAMS),$(OUT)/$(p) && $(OUT)/$(p)_float &&) true

clean:
	rm -rf $(OUT)
