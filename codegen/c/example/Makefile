# Build the example: integrate a generated scenario with the vscmg C API, no Python.
#
#   vscmg codegen examples/scenarios/balanced_wheels.toml -o out
#   make -C codegen/c/example GEN=$PWD/out BUILD=$PWD/out/build
#   out/build/example
#
# Variables:
#   GEN    folder written by `vscmg codegen` (holds NAME.c, NAME.h, vscmg_api.c, vscmg_api.h,
#          vscmg_example_util.h)
#   NAME   the --name given to vscmg codegen; read from GEN's NAME_manifest.json when not given
#   BUILD  where objects and the program go (default: GEN/build)
#   OPT    optimisation flags (default -O2)
#   REAL   double or float; read from the generated header when not given
#   CC     the C compiler (make's default, cc)
GEN ?= .
MANIFESTS := $(notdir $(wildcard $(GEN)/*_manifest.json))
NAME ?= $(patsubst %_manifest.json,%,$(MANIFESTS))
ifneq ($(words $(NAME)),1)
$(error GEN=$(GEN) must hold exactly one vscmg codegen output (a NAME_manifest.json); found: $(or $(MANIFESTS),none). Give NAME=)
endif
BUILD ?= $(GEN)/build
OPT ?= -O2
NAME_UC := $(shell echo '$(NAME)' | tr '[:lower:]' '[:upper:]')
REAL ?= $(shell grep -q '^\#define casadi_real float' '$(GEN)/$(NAME).h' && echo float || echo double)

WARN = -std=c99 -Wall -Wextra -Wpedantic -Werror
# CasADi's generated functions do not use all of their arguments (iw, w, mem): the only warning
# turned off, and only for the generated file.
GENWARN = $(WARN) -Wno-unused-parameter
CPPFLAGS = -I'$(GEN)' -DVSCMG_API_REAL=$(REAL)
SRCDIR := $(dir $(lastword $(MAKEFILE_LIST)))

.PHONY: all clean
all: $(BUILD)/example

$(BUILD):
	mkdir -p '$(BUILD)'

$(BUILD)/$(NAME).o: $(GEN)/$(NAME).c $(GEN)/$(NAME).h | $(BUILD)
	$(CC) $(GENWARN) $(OPT) $(CPPFLAGS) -c '$(GEN)/$(NAME).c' -o '$@'

$(BUILD)/vscmg_api.o: $(GEN)/vscmg_api.c $(GEN)/vscmg_api.h | $(BUILD)
	$(CC) $(WARN) $(OPT) $(CPPFLAGS) -c '$(GEN)/vscmg_api.c' -o '$@'

$(BUILD)/main.o: $(SRCDIR)main.c $(GEN)/$(NAME).h $(GEN)/vscmg_api.h $(GEN)/vscmg_example_util.h | $(BUILD)
	$(CC) $(WARN) $(OPT) $(CPPFLAGS) -DMODEL=$(NAME) -DMODEL_UC=$(NAME_UC) -c '$(SRCDIR)main.c' -o '$@'

$(BUILD)/example: $(BUILD)/main.o $(BUILD)/$(NAME).o $(BUILD)/vscmg_api.o
	$(CC) -o '$@' $^ -lm

clean:
	rm -f '$(BUILD)/example' '$(BUILD)/main.o' '$(BUILD)/$(NAME).o' '$(BUILD)/vscmg_api.o'
	rm -f '$(BUILD)/control_example' '$(BUILD)/control_main.o' '$(BUILD)/vscmg_api_control.o'
	rm -f '$(BUILD)/mpc_example' '$(BUILD)/mpc_main.o' '$(BUILD)/$(NAME)_mpc.o' '$(BUILD)/vscmg_api_mpc.o'

# The closed loop (a scenario with a [control] table): `make control`, then BUILD/control_example.
.PHONY: control
control: $(BUILD)/control_example

$(BUILD)/vscmg_api_control.o: $(GEN)/vscmg_api_control.c $(GEN)/vscmg_api_control.h $(GEN)/vscmg_api.h | $(BUILD)
	$(CC) $(WARN) $(OPT) $(CPPFLAGS) -c '$(GEN)/vscmg_api_control.c' -o '$@'

$(BUILD)/control_main.o: $(SRCDIR)control_main.c $(GEN)/$(NAME).h $(GEN)/vscmg_api_control.h $(GEN)/vscmg_example_util.h | $(BUILD)
	$(CC) $(WARN) $(OPT) $(CPPFLAGS) -DMODEL=$(NAME) -DMODEL_UC=$(NAME_UC) -c '$(SRCDIR)control_main.c' -o '$@'

$(BUILD)/control_example: $(BUILD)/control_main.o $(BUILD)/$(NAME).o $(BUILD)/vscmg_api.o $(BUILD)/vscmg_api_control.o
	$(CC) -o '$@' $^ -lm

# The onboard MPC (a scenario with an [mpc] table): `make mpc`, then BUILD/mpc_example. The MPC's unit
# is large (seconds to minutes to compile): OPT=-O1 compiles it faster.
.PHONY: mpc
mpc: $(BUILD)/mpc_example

$(BUILD)/$(NAME)_mpc.o: $(GEN)/$(NAME)_mpc.c $(GEN)/$(NAME)_mpc.h | $(BUILD)
	$(CC) $(GENWARN) $(OPT) $(CPPFLAGS) -c '$(GEN)/$(NAME)_mpc.c' -o '$@'

$(BUILD)/vscmg_api_mpc.o: $(GEN)/vscmg_api_mpc.c $(GEN)/vscmg_api_mpc.h $(GEN)/vscmg_api.h | $(BUILD)
	$(CC) $(WARN) $(OPT) $(CPPFLAGS) -c '$(GEN)/vscmg_api_mpc.c' -o '$@'

$(BUILD)/mpc_main.o: $(SRCDIR)mpc_main.c $(GEN)/$(NAME).h $(GEN)/$(NAME)_mpc.h $(GEN)/vscmg_api_mpc.h $(GEN)/vscmg_example_util.h | $(BUILD)
	$(CC) $(WARN) $(OPT) $(CPPFLAGS) -DMODEL=$(NAME) -DMODEL_UC=$(NAME_UC) -c '$(SRCDIR)mpc_main.c' -o '$@'

$(BUILD)/mpc_example: $(BUILD)/mpc_main.o $(BUILD)/$(NAME).o $(BUILD)/vscmg_api.o $(BUILD)/$(NAME)_mpc.o $(BUILD)/vscmg_api_mpc.o
	$(CC) -o '$@' $^ -lm
