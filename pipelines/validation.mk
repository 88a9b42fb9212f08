# make validation: the bulk chute of a preset against the paper and against theory
# (docs/validation.md): steady state, depth profiles, bulk solid fraction and inertial number,
# Bagnold's velocity profile, sigma_zz against the weight above, sigma_xz/sigma_zz against tan theta.
include pipelines/runs.mk

VAL ?= $(OUT)/validation
# VAL_SRC: the run to validate, by default the preset's bulk (any chute run works: e.g. the
# intruder-checks fork, which continues the bulk further, with --species 0 keeping its bulk only)
VAL_SRC ?= $(OUT)/bulk/th$(THETA).h5

# VAL_T_MIN: start of the averaging window (default: the run's steady_time marker; a run that is
# not steady by dem-run's rule has none, and then every frame is averaged, which
# validation.md says).
VAL_T_MIN ?=
$(VAL)/window.params: gs-always
	@bash pipelines/stamp.sh $@ t_min=$(VAL_T_MIN) src=$(VAL_SRC)

$(VAL)/profile.h5: $(VAL_SRC) $(VAL)/window.params | bin/cg-fields
	@mkdir -p $(@D)
	bin/cg-fields $< --species 0 -q -o $@ --text $(VAL)/profile.txt $(if $(VAL_T_MIN),--t-min $(VAL_T_MIN))

$(VAL)/validation.md: $(VAL)/profile.h5 $(VAL_SRC) pipelines/validation.py
	/usr/bin/python3 pipelines/validation.py $(VAL_SRC) $(VAL)/profile.h5 $(VAL) $(PRESET)

$(VAL)/profiles.png: $(VAL)/validation.md pipelines/validation.gp
	gnuplot -e "dir='$(VAL)'; preset='$(PRESET)'" pipelines/validation.gp

.PHONY: validation
validation: $(VAL)/validation.md $(VAL)/profiles.png
	@echo "validation: $(VAL)/validation.md, $(VAL)/profiles.png"

# make intruder-checks: from dem-run's own output. One run forked from the end of the preset's
# bulk with intruders of both CHECK_SIZES at the two upper heights of Z_I (one per (S, z_I),
# spread along x in that order, so that same-height ones are half a box apart), run CHECK_TIME further;
# averages from RELAX after the fork. Then voro-nu, cg-fields (bulk species), forces-decompose,
# and pipelines/intruder_checks.py: height against the anchor, downslope balance, and the two
# estimates of F_c (docs/validation.md).
CHECK_SIZES ?= 2.4 1
CHECK_Z     ?= $(wordlist 2,3,$(Z_I))
CHECK_TIME  ?= $(RUN_TIME)
CHK := $(OUT)/validation/checks
CHECK_INSERT := $(foreach s,$(CHECK_SIZES),$(foreach z,$(CHECK_Z),--insert $(s)$(,)$(z)$(,)$(SPRING_K)))
CHECK_TEND := $(call gs_calc,$(T_BULK) + $(CHECK_TIME))
CHECK_TMIN := $(call gs_calc,$(T_BULK) + $(RELAX))

$(CHK)/params: gs-always
	@bash pipelines/stamp.sh $@ cfg=$(CFG_SUM) insert="$(CHECK_INSERT)" mu_bi=$(MU_BI) theta=$(THETA) \
	  t_end=$(CHECK_TEND) fi=$(FRAME_INTERVAL)

$(CHK)/run.h5: $(CHK)/params $(OUT)/bulk/th$(THETA).h5 $(PRESET_CFG) | bin/dem-run
	@GS_NEWER="$?" bash pipelines/dem.sh $@ $< $(RUN_THREADS) --config $(PRESET_CFG) \
	  --input $(OUT)/bulk/th$(THETA).h5 --frame -1 $(CHECK_INSERT) --mu-bi $(MU_BI) --theta $(THETA) \
	  --t-end $(CHECK_TEND) --frame-interval $(FRAME_INTERVAL)

$(CHK)/voro.h5: $(CHK)/run.h5 | bin/voro-nu
	bin/voro-nu -q $< -o $@ --t-min $(CHECK_TMIN)

$(CHK)/fields.h5: $(CHK)/run.h5 | bin/cg-fields
	bin/cg-fields -q $< --species 0 -o $@ --t-min $(CHECK_TMIN)

$(CHK)/dec.h5: $(CHK)/run.h5 $(CHK)/fields.h5 $(CHK)/voro.h5 | bin/forces-decompose
	bin/forces-decompose -q $< --fields $(word 2,$^) --voro $(word 3,$^) -o $@ --t-min $(CHECK_TMIN)

$(OUT)/validation/intruders.md: $(CHK)/dec.h5 pipelines/intruder_checks.py
	/usr/bin/python3 pipelines/intruder_checks.py $@ $(CHK)/dec.txt

.PHONY: intruder-checks
intruder-checks: $(OUT)/validation/intruders.md
