"""Test helpers: a wind field with every profile active, and random cable states."""

WIND = {"wind_speed": 3.0, "wind_pulse_A": -6.0, "wind_pulse_x0": -900.0, "wind_pulse_x1": 700.0,
        "wind_table_n": 3, "wind_table_x[1]": -800.0, "wind_table_x[2]": -100.0, "wind_table_x[3]": 400.0,
        "wind_table_v[1]": 2.0, "wind_table_v[2]": -4.0, "wind_table_v[3]": 1.0}


def random_state(rng, n, x0):
    x = x0.copy()
    x[0] = rng.uniform(-300, 300)
    x[2] = rng.uniform(30, 60)
    x[3] = rng.uniform(-3, 3)
    x[4:4 + n] = rng.uniform(-0.5, 1.4, n)
    x[4 + n:4 + 2 * n] = rng.uniform(-0.2, 0.2, n)
    x[4 + 2 * n] = rng.uniform(20, 200)
    x[5 + 2 * n] = rng.uniform(-5, 5)
    return x
