"""The paper's published figures (Williams, Sgarioto, Trivailo 2006) that the studies
compare with: one place for every number quoted in REPRODUCTION.md."""

TRAIL_M = 405.60  # initial horizontal trail of the tip behind the aircraft (Table 1 case)
ALTITUDE_ERROR_M = 122.29  # initial altitude of the tip above the first target
TARGET_H_M = 2.0  # altitude of both targets (Table 1)
FIRST_TARGET_X_M = 400.0  # where the first target lies (Table 1), the aircraft starting at x = 0
DEFLECTION_M = {0.0: 73.0, 50.0: 88.5, 110.0: 132.4}  # largest lateral deflection by hill height h_t
GUST_COST_CHANGE = (0.10, 0.20)  # head gusts lower, tail gusts raise the cost by about this fraction
HEAD_WIND_EXTRA_S = 5.0  # the manoeuvre takes about this much longer at the strongest head wind
STRONGEST_WIND_M_S = 19.0  # the wind study's largest amplitude v_w
