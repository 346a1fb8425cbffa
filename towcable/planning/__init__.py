"""Planning and checking one manoeuvre: solve, independent re-simulation (rigid and
elastic), the towed equilibrium, open-loop and stand-alone FMU flights."""
