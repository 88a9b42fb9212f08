# Granular Saffman: a pipeline of small DEM / analysis tools.  GNU Make only.
#
#   make              build every tool into bin/
#   make test         build and run every test, ending with "N passed, N failed"
#   make figure4      the main job (PRESET=quick by default)
#   make bench        throughput benchmark against LAMMPS
#   make SANITIZE=address,undefined test   debug build with sanitizers (objects in build/san/)
#   make MARCH=x86-64-v2                   portable binaries (default: -march=native)

SHELL := /bin/bash
.DEFAULT_GOAL := all
# Use every core unless -j was given (independent simulations and compiles run side by side).
ifeq ($(filter -j% j%,$(MAKEFLAGS)),)
  MAKEFLAGS += -j$(shell nproc 2>/dev/null || echo 2)
endif

PRESET   ?= quick
MARCH    ?= native
SANITIZE ?=
PYTHON   ?= /usr/bin/python3

CXX      ?= g++
# O: root of the object tree (several checkouts or agents can build side by side with O=...).
O        ?= build
ifeq ($(SANITIZE),)
  BUILD  := $(O)/opt
  OPTFLAGS := -O3 -march=$(MARCH) -DNDEBUG
else
  BUILD  := $(O)/san
  OPTFLAGS := -O1 -g -fno-omit-frame-pointer -fsanitize=$(SANITIZE)
endif

HDF5_INC := /usr/include/hdf5/serial
HDF5_LIB := /usr/lib/x86_64-linux-gnu/hdf5/serial
CPPFLAGS += -Ilib -isystem /usr/include/eigen3 -isystem $(HDF5_INC) -isystem /usr/include/voro++
CXXFLAGS += -std=c++17 -Wall -Wextra -fopenmp -fno-math-errno $(OPTFLAGS) -MMD -MP
LDFLAGS  += -fopenmp $(if $(SANITIZE),-fsanitize=$(SANITIZE))
LDLIBS   += -L$(HDF5_LIB) -lhdf5_hl -lhdf5 -lvoro++ -lpthread

GIT_REV  := $(shell git rev-parse --short=12 HEAD 2>/dev/null || echo unknown)$(shell git diff --quiet HEAD 2>/dev/null || echo -dirty)
VERSION  := 0.1.0

LIB_SRC  := $(wildcard lib/*.cpp)
LIB_OBJ  := $(LIB_SRC:%.cpp=$(BUILD)/%.o)
LIB_A    := $(BUILD)/libgsaff.a
TOOLS    := $(notdir $(patsubst %/,%,$(dir $(wildcard tools/*/main.cpp))))
BINS     := $(TOOLS:%=bin/%)
TEST_SRC := $(wildcard tests/unit/test_*.cpp)
TEST_BIN := $(TEST_SRC:tests/unit/%.cpp=$(BUILD)/tests/%)
# Small programs that write hand-made input files for the tool tests.
FIX_SRC  := $(wildcard tests/fixtures/*.cpp)
FIX_BIN  := $(FIX_SRC:tests/fixtures/%.cpp=$(BUILD)/fixtures/%)

# Keep intermediate objects and every pipeline product (never delete a finished run).
.SECONDARY:

.PHONY: all deps test unit-tests golden-tests bench clean figure4 help
all: deps-ok $(BINS)

# Dependencies come from Debian only; this installs what is missing (or says how).
deps-ok: pipelines/deps.sh
	@bash pipelines/deps.sh build

.PHONY: deps-ok

# The version stamp is rebuilt only when the git revision changes. Objects need it to exist
# (order-only); only those that include it depend on it (through -MMD), so a commit does
# not recompile everything.
$(BUILD)/version.hpp: FORCE
	@mkdir -p $(dir $@)
	@echo '#pragma once' > $@.tmp
	@echo '#define GSAFF_VERSION "$(VERSION)"' >> $@.tmp
	@echo '#define GSAFF_GIT_REV "$(GIT_REV)"' >> $@.tmp
	@cmp -s $@.tmp $@ && rm -f $@.tmp || mv $@.tmp $@
FORCE:
.PHONY: FORCE

$(BUILD)/lib/%.o: lib/%.cpp | $(BUILD)/version.hpp deps-ok
	@mkdir -p $(dir $@)
	$(CXX) $(CPPFLAGS) -I$(BUILD) $(CXXFLAGS) -c $< -o $@

$(LIB_A): $(LIB_OBJ)
	@rm -f $@
	ar rcs $@ $^

$(BUILD)/tools/%.o: tools/%.cpp | $(BUILD)/version.hpp deps-ok
	@mkdir -p $(dir $@)
	$(CXX) $(CPPFLAGS) -I$(BUILD) $(CXXFLAGS) -c $< -o $@

bin/%: $(BUILD)/tools/%/main.o $(LIB_A)
	@mkdir -p bin
	$(CXX) $(LDFLAGS) $^ -o $@ $(LDLIBS)

$(BUILD)/tests/%.o: tests/unit/%.cpp | $(BUILD)/version.hpp deps-ok
	@mkdir -p $(dir $@)
	$(CXX) $(CPPFLAGS) -I$(BUILD) $(CXXFLAGS) -c $< -o $@

$(BUILD)/tests/%: $(BUILD)/tests/%.o $(LIB_A)
	$(CXX) $(LDFLAGS) $^ -o $@ $(LDLIBS) -lgtest -lgtest_main

$(BUILD)/fixtures/%.o: tests/fixtures/%.cpp | $(BUILD)/version.hpp deps-ok
	@mkdir -p $(dir $@)
	$(CXX) $(CPPFLAGS) -I$(BUILD) $(CXXFLAGS) -c $< -o $@

$(BUILD)/fixtures/%: $(BUILD)/fixtures/%.o $(LIB_A)
	$(CXX) $(LDFLAGS) $^ -o $@ $(LDLIBS)

# make test: every GoogleTest binary and every golden/tool test script, one summary line.
test: deps-ok
	@bash pipelines/deps.sh test
	@$(MAKE) --no-print-directory $(BINS) $(TEST_BIN) $(FIX_BIN)
	@GSAFF_FIXTURES=$(CURDIR)/$(BUILD)/fixtures bash tests/run_all.sh $(BUILD)/tests

# Build a single unit-test binary: make unit T=test_h5
unit: $(BUILD)/tests/$(T)
	$(BUILD)/tests/$(T)

help:
	@sed -n '1,12p' Makefile

clean:
	rm -rf build bin

-include $(wildcard pipelines/*.mk)
-include $(LIB_OBJ:.o=.d) $(TEST_BIN:%=%.d) $(FIX_BIN:%=%.d) $(BINS:bin/%=$(BUILD)/tools/%/main.d)
