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
GUST_X_M = (200.0, 400.0)  # eq 68: the stretch of x over which the gust study's pulse blows
WIND_X_M = (0.0, 800.0)  # eq 69: the stretch of x over which the wind study's steady wind blows


def hill(height_m: float) -> dict[str, object]:
    """The scenario overrides for the paper's hill of eq 67, h_t = height_m."""
    return {"terrain.kind": "hill", "terrain.height": height_m}


def gust(amplitude_m_s: float) -> dict[str, object]:
    """The scenario overrides for the gust study's half-sine pulse (eq 68): amplitude_m_s
    along x (negative: a head gust) over GUST_X_M."""
    return {"wind.pulse_amplitude": amplitude_m_s, "wind.pulse_x0": GUST_X_M[0], "wind.pulse_x1": GUST_X_M[1]}


def steady_wind(speed_m_s: float) -> dict[str, object]:
    """The scenario overrides for the wind study's pulse (eq 69): speed_m_s along x
    (negative: a head wind) over WIND_X_M."""
    return {"wind.pulse_amplitude": speed_m_s, "wind.pulse_x0": WIND_X_M[0], "wind.pulse_x1": WIND_X_M[1]}
