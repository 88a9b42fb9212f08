# Sweep of the paper preset: the paper's parameters and sweeps (PARAMETERS.md). Run lengths
# from ../shared/notes/statistics.md, see docs/reproduce.md. Meant for a cluster:
#   make -j 64 figure4 PRESET=paper LAUNCH='srun -n1 -c2' RUN_THREADS=2
SIZES        ?= 0.5 1 1.5 2 2.4 2.8 3.2
Z_I          ?= 5 15 23
Z_MID        ?= 15
Z_UP         ?= 23
SPRING_K     ?= 20
THETA        ?= 22
MU_BI        ?= 0.5
S_ALT        ?= 2.4
MU_BI_ALT    ?= 0
# k = infinity (height held) at every size; the angle study at S_ALT (Fig. S1)
K_ALT        ?= inf
THETA_ALT    ?= 23 24 25 26
# steady from t ~ 450 (docs/validation.md); the last replica forks 3 x REPLICA_GAP = 120 earlier
T_BULK       ?= 600
# 1500 time units per run and 4 replicas: 6000 time units per (S, z_I) point
RUN_TIME     ?= 1500
RELAX        ?= 20
FRAME_INTERVAL ?= 10
REPLICAS     ?= 4
# replicas fork from bulk frames this far apart (> the 13-22 decorrelation time of the height)
REPLICA_GAP  ?= 40
FIT_Z_MIN    ?= 7.5
# one thread: with other work on the cores, 2 OpenMP threads ran 10x slower (measured)
BULK_THREADS ?= 1
RUN_THREADS  ?= 1
# make intruder-checks (docs/validation.md): one fork, S = 2.4 and 1 at z_I = 15 and 23. The
# S = 2.4 rise expected from the paper's fits, ~0.3 F_gz / k = 0.2 d, against a height that
# wanders +-0.3 d with 13-22 time units of correlation (shared notes): ~330 units of averaging
# give an interval of ~+-0.15 d per intruder, enough to see it above its anchor.
CHECK_TIME   ?= 350
