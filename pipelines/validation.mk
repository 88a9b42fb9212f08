# make validation: the bulk chute of a preset against the paper and against theory
# (docs/validation.md): steady state, depth profiles, bulk solid fraction and inertial number,
# Bagnold's velocity profile, sigma_zz against the weight above, sigma_xz/sigma_zz against tan theta.
include pipelines/runs.mk

VAL := $(OUT)/validation

# VAL_T_MIN: start of the averaging window (default: the run's steady_time marker; a run that is
# not steady by dem-run's rule has none, and then every frame is averaged, which
# validation.md says).
VAL_T_MIN ?=
$(VAL)/window.params: gs-always
	@bash pipelines/stamp.sh $@ t_min=$(VAL_T_MIN)

$(VAL)/profile.h5: $(OUT)/bulk/th$(THETA).h5 $(VAL)/window.params | bin/cg-fields
	@mkdir -p $(@D)
	bin/cg-fields $< --species 0 -q -o $@ --text $(VAL)/profile.txt $(if $(VAL_T_MIN),--t-min $(VAL_T_MIN))

$(VAL)/validation.md: $(VAL)/profile.h5 $(OUT)/bulk/th$(THETA).h5 pipelines/validation.py
	/usr/bin/python3 pipelines/validation.py $(OUT)/bulk/th$(THETA).h5 $(VAL)/profile.h5 $(VAL) $(PRESET)

$(VAL)/profiles.png: $(VAL)/validation.md pipelines/validation.gp
	gnuplot -e "dir='$(VAL)'; preset='$(PRESET)'" pipelines/validation.gp

.PHONY: validation
validation: $(VAL)/validation.md $(VAL)/profiles.png
	@echo "validation: $(VAL)/validation.md, $(VAL)/profiles.png"

# make intruder-checks: from dem-run's own output, one run per size of CHECK_SIZES (replica 0,
# the preset's k, mu_bi and angle): height against the anchor, downslope balance, and the two
# estimates of F_c (docs/validation.md, pipelines/intruder_checks.py).
CHECK_SIZES ?= 2.4 1
CHECK_DECS := $(foreach s,$(CHECK_SIZES),$(call gs_run,$(s),$(MU_BI),$(SPRING_K),$(THETA),0)/dec.h5)

$(VAL)/intruders.md: $(CHECK_DECS) pipelines/intruder_checks.py
	@mkdir -p $(@D)
	/usr/bin/python3 pipelines/intruder_checks.py $@ $(CHECK_DECS:.h5=.txt)

.PHONY: intruder-checks
intruder-checks: $(VAL)/intruders.md
