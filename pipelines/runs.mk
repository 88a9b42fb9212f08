# The simulations and the per-run analysis shared by every figure (docs/reproduce.md).
#
#   make figure4                       PRESET=quick (default), products under out/quick/
#   make figure4 PRESET=paper LAUNCH='srun -n1 -c2' RUN_THREADS=2 -j 64
#   make runs                          only the simulations and their analysis
#   make figure4 OUT=/tmp/x            another output root
#
# A preset is data/$(PRESET).cfg (dem-run options: box, contacts, angle) plus data/$(PRESET).mk
# (the sweep: sizes, heights, run lengths, replicas). One bulk steady state per angle is run
# once; every intruder run forks from one of its last frames (replica r from the frame
# r * REPLICA_GAP before the end), inserts one intruder per height of Z_I (all of size S) and
# runs RUN_TIME further. Averages start RELAX after the fork.
ifndef GSAFF_RUNS_MK
GSAFF_RUNS_MK := 1

PRESET_CFG := data/$(PRESET).cfg
PRESET_MK  := data/$(PRESET).mk
ifeq ($(wildcard $(PRESET_MK)),)
  $(error PRESET=$(PRESET): no $(PRESET_MK) (presets: $(patsubst data/%.mk,%,$(wildcard data/*.mk))))
endif
include $(PRESET_MK)

OUT    ?= out/$(PRESET)
LAUNCH ?=
BULK_THREADS ?= 1
RUN_THREADS  ?= 1

# Floating-point arithmetic for times (make has none); evaluated once per run at parse time.
gs_calc = $(shell awk 'BEGIN { printf "%.10g", $(1) }')
gs_seq  = $(shell seq 0 $$(( $(1) - 1 )))

# A run is identified by (S, mu_bi, k, theta, replica); its directory name encodes them and the
# figure scripts read them back from it (pipelines/figdata.py).
gs_run = $(OUT)/runs/S$(1)_mb$(2)_k$(3)_th$(4)_r$(5)

REPLICA_IDS := $(call gs_seq,$(REPLICAS))

# The runs of each figure: main sweep (fits, Fig. 2-4), friction (Fig. 4c), k = inf, angle (S1).
RUNS_MAIN  := $(foreach s,$(SIZES),$(foreach r,$(REPLICA_IDS),$(call gs_run,$(s),$(MU_BI),$(SPRING_K),$(THETA),$(r))))
RUNS_MU    := $(foreach m,$(MU_BI_ALT),$(foreach r,$(REPLICA_IDS),$(call gs_run,$(S_ALT),$(m),$(SPRING_K),$(THETA),$(r))))
RUNS_K     := $(foreach k,$(K_ALT),$(foreach s,$(SIZES),$(foreach r,$(REPLICA_IDS),$(call gs_run,$(s),$(MU_BI),$(k),$(THETA),$(r)))))
RUNS_THETA := $(foreach t,$(THETA_ALT),$(foreach r,$(REPLICA_IDS),$(call gs_run,$(S_ALT),$(MU_BI),$(SPRING_K),$(t),$(r))))
RUNS_ALL   := $(sort $(RUNS_MAIN) $(RUNS_MU) $(RUNS_K) $(RUNS_THETA))

DEC_MAIN  := $(RUNS_MAIN:%=%/dec.h5)
DEC_MU    := $(RUNS_MU:%=%/dec.h5)
DEC_K     := $(RUNS_K:%=%/dec.h5)
DEC_THETA := $(RUNS_THETA:%=%/dec.h5)

# Binaries are order-only prerequisites: built when missing or out of date, but a rebuilt tool
# does not re-run finished simulations (remove out/<preset>/runs/... to redo them).
# Parameter stamps (pipelines/stamp.sh) are rewritten only when their content changes, so a
# changed RUN_TIME, angle or config re-runs exactly what it affects and nothing else.
export LAUNCH
# phony (FORCE of the Makefile counts as an intermediate under .SECONDARY: and never fires)
.PHONY: gs-always gs-deps-figures
gs-always:
# the figure tables need python3 (pipelines/deps.sh installs it like the other packages)
gs-deps-figures:
	@bash pipelines/deps.sh figures
CFG_SUM = $$(sha256sum $(PRESET_CFG) | cut -c1-16)

# ---- bulk steady state, one per angle
$(OUT)/bulk/th%.params: gs-always
	@bash pipelines/stamp.sh $@ cfg=$(CFG_SUM) theta=$* t_end=$(T_BULK) fi=$(FRAME_INTERVAL)

$(OUT)/bulk/th%.h5: $(OUT)/bulk/th%.params $(PRESET_CFG) | bin/dem-run
	@GS_NEWER="$?" bash pipelines/dem.sh $@ $< $(BULK_THREADS) --config $(PRESET_CFG) --scenario chute \
	  --theta $* --t-end $(T_BULK) --frame-interval $(FRAME_INTERVAL)

# ---- intruder runs: the values of one run are target-specific variables of its directory.
# $(1) S, $(2) mu_bi, $(3) k, $(4) theta, $(5) replica
define gs_run_rules
$(call gs_run,$(1),$(2),$(3),$(4),$(5))/%: RUN_S := $(1)
$(call gs_run,$(1),$(2),$(3),$(4),$(5))/%: RUN_MB := $(2)
$(call gs_run,$(1),$(2),$(3),$(4),$(5))/%: RUN_K := $(3)
$(call gs_run,$(1),$(2),$(3),$(4),$(5))/%: RUN_TH := $(4)
$(call gs_run,$(1),$(2),$(3),$(4),$(5))/%: RUN_FRAME := $(call gs_calc,-1 - $(5) * $(REPLICA_GAP) / $(FRAME_INTERVAL))
$(call gs_run,$(1),$(2),$(3),$(4),$(5))/%: RUN_TEND := $(call gs_calc,$(T_BULK) - $(5) * $(REPLICA_GAP) + $(RUN_TIME))
$(call gs_run,$(1),$(2),$(3),$(4),$(5))/%: RUN_TMIN := $(call gs_calc,$(T_BULK) - $(5) * $(REPLICA_GAP) + $(RELAX))
$(call gs_run,$(1),$(2),$(3),$(4),$(5))/run.h5: $(OUT)/bulk/th$(4).h5
endef
$(foreach s,$(SIZES),$(foreach r,$(REPLICA_IDS),$(eval $(call gs_run_rules,$(s),$(MU_BI),$(SPRING_K),$(THETA),$(r)))))
$(foreach m,$(MU_BI_ALT),$(foreach r,$(REPLICA_IDS),$(eval $(call gs_run_rules,$(S_ALT),$(m),$(SPRING_K),$(THETA),$(r)))))
$(foreach k,$(K_ALT),$(foreach s,$(SIZES),$(foreach r,$(REPLICA_IDS),$(eval $(call gs_run_rules,$(s),$(MU_BI),$(k),$(THETA),$(r))))))
$(foreach t,$(THETA_ALT),$(foreach r,$(REPLICA_IDS),$(eval $(call gs_run_rules,$(S_ALT),$(MU_BI),$(SPRING_K),$(t),$(r)))))

$(OUT)/runs/%/params: gs-always
	@bash pipelines/stamp.sh $@ cfg=$(CFG_SUM) S=$(RUN_S) z_I="$(Z_I)" k=$(RUN_K) mu_bi=$(RUN_MB) \
	  theta=$(RUN_TH) frame=$(RUN_FRAME) t_end=$(RUN_TEND) fi=$(FRAME_INTERVAL)

# Fork the bulk (bulk file: the run's other prerequisite, set above), one intruder per height.
$(OUT)/runs/%/run.h5: $(OUT)/runs/%/params $(PRESET_CFG) | bin/dem-run
	@GS_NEWER="$?" bash pipelines/dem.sh $@ $< $(RUN_THREADS) --config $(PRESET_CFG) \
	  --input $(OUT)/bulk/th$(RUN_TH).h5 --frame $(RUN_FRAME) \
	  $(foreach z,$(Z_I),--insert $(RUN_S)$(,)$(z)$(,)$(RUN_K)) --mu-bi $(RUN_MB) --theta $(RUN_TH) \
	  --t-end $(RUN_TEND) --frame-interval $(FRAME_INTERVAL)

$(OUT)/runs/%/voro.h5: $(OUT)/runs/%/run.h5 | bin/voro-nu
	bin/voro-nu -q $< -o $@ --t-min $(RUN_TMIN)

# the bulk species only: the intruders' own mass must not enter the bulk profile
$(OUT)/runs/%/fields.h5: $(OUT)/runs/%/run.h5 | bin/cg-fields
	bin/cg-fields -q $< --species 0 -o $@ --t-min $(RUN_TMIN)

$(OUT)/runs/%/dec.h5: $(OUT)/runs/%/run.h5 $(OUT)/runs/%/fields.h5 $(OUT)/runs/%/voro.h5 | bin/forces-decompose
	bin/forces-decompose -q $< --fields $(word 2,$^) --voro $(word 3,$^) -o $@ --t-min $(RUN_TMIN)

# Fig. 3: fields co-moving with the intruder anchored nearest Z_MID (its row from voro-nu's
# summary), bulk and intruders included so that the intruder's own stress shows.
$(OUT)/runs/%/map.h5: $(OUT)/runs/%/run.h5 $(OUT)/runs/%/voro.h5 | bin/cg-fields
	bin/cg-fields -q $< --coordinates intruder --fields nu P P_L --no-errors \
	  --center $$(awk -v z=$(Z_MID) '!/^#/ && NF { d = $$4 - z; d = d < 0 ? -d : d; if (best == "" || d < best) { best = d; row = $$1 } } END { print row }' $(basename $(word 2,$^)).txt) \
	  --section $(@D)/section.h5 -o $@ --t-min $(RUN_TMIN)

, := ,
.PHONY: runs
runs: $(DEC_MAIN) $(DEC_MU) $(DEC_K) $(DEC_THETA)
endif
