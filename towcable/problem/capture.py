"""What happens when the tip takes a payload off the ground, and what it costs the cable.

"paper": the payload is added to the tip mass with every state continuous (as the paper
does): it is taken to the tip's speed without any force, an impulse m_p |v_tip| that no
part of the cable carries. "impulsive": an inelastic capture of the payload at rest by the
rigid-link chain, the aircraft's motion and the reel rate held; the FMU's capture outputs
give the link rates after it, the impulse each link, the winch and the tow point carry,
and the energy it dissipates (cable.h)."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

CAPTURE_MODELS = ("paper", "impulsive")


@dataclass(frozen=True)
class Capture:
    """One capture at the state just before it. The impulse fields are those of the
    model: None where it has none."""

    model: str
    payload_mass_kg: float
    tip_ground_velocity_mps: tuple[float, ...]  # (vx, vh), or in 3-D (vx, vy, vh)
    relative_speed_mps: float  # of the tip to the payload at rest
    impulse_links_Ns: tuple[float, ...] | None = None  # tension impulse of each link (impulsive)
    impulse_winch_Ns: float | None = None
    impulse_tow_point_Ns: tuple[float, ...] | None = None  # (x, h), or in 3-D (x, y, h), on the cable
    energy_dissipated_J: float | None = None
    impulse_ignored_Ns: float | None = None  # the paper's: m_p |v_tip|, carried by nothing

    @property
    def tip_ground_speed_mps(self) -> float:
        return float(np.linalg.norm(self.tip_ground_velocity_mps))

    @property
    def tow_point_impulse_Ns(self) -> float | None:
        """The magnitude of the tow point's impulse (impulsive)."""
        return None if self.impulse_tow_point_Ns is None else float(np.linalg.norm(self.impulse_tow_point_Ns))

    @property
    def largest_link_impulse_Ns(self) -> float | None:
        """The largest tension impulse of any link, either sign (impulsive)."""
        return None if self.impulse_links_Ns is None else max(map(abs, self.impulse_links_Ns))

    def to_dict(self) -> dict:
        """JSON-shaped: sequences as lists, with the ground speed."""
        d = {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}
        return {**d, "tip_ground_speed_mps": self.tip_ground_speed_mps}

    @classmethod
    def from_dict(cls, d: dict) -> "Capture":
        fields = {k: v for k, v in d.items() if k != "tip_ground_speed_mps"}
        for key in ("tip_ground_velocity_mps", "impulse_links_Ns", "impulse_tow_point_Ns"):
            if fields.get(key) is not None:
                fields[key] = tuple(fields[key])
        return cls(**fields)


def impulsive_jump(n_links: int, payload_mass: float, dims: int = 2) -> tuple[dict[str, str], dict[str, float]]:
    """The impulsive capture as an event map of the cable FMU of `dims` dimensions: the link
    rates that jump to its capture outputs (in 3-D those of both angles), and the tunable
    that makes them the capture of payload_mass."""
    rates = ("omega", "omega_phi") if dims == 3 else ("omega",)
    return ({f"{r}[{j}]": f"{r}_captured[{j}]" for r in rates for j in range(1, n_links + 1)},
            {"m_capture": payload_mass})


def capture_at(fmu, x: np.ndarray, payload_mass: float, model: str) -> tuple[Capture, np.ndarray]:
    """The capture of payload_mass at rest by the tip at state x (the FMU's tip mass is the
    one before it), and the state just after it: x itself for the paper's model, the link
    rates jumped for the impulsive one. A 3-D FMU (one with y_tip) gives 3-D vectors."""
    if model not in CAPTURE_MODELS:
        raise ValueError(f"capture model {model!r}: allowed values are {', '.join(CAPTURE_MODELS)}")
    n, dims = fmu.n, 3 if "y_tip" in fmu.output_names else 2
    u = np.zeros(fmu.nu)
    axes = ("x", "y", "h") if dims == 3 else ("x", "h")
    velocity = tuple(float(v) for v in fmu.outputs_at(x, u, [f"v{a}_tip" for a in axes]))
    speed = float(np.linalg.norm(velocity))
    if model == "paper":
        return Capture(model, payload_mass, velocity, speed, impulse_ignored_Ns=payload_mass * speed), x.copy()
    jump, tunables = impulsive_jump(n, payload_mass, dims)
    tow = [f"impulse_tow_{a}" for a in axes]
    names = [*jump.values(), *(f"impulse_link[{j}]" for j in range(1, n + 1)), "impulse_winch", *tow,
             "capture_energy_loss"]
    fmu.set_tunable(tunables)
    try:
        y = fmu.outputs_at(x, u, names)
    finally:
        fmu.set_tunable({name: 0.0 for name in tunables})
    after = x.copy()
    after[[fmu.state_names.index(state) for state in jump]] = y[:len(jump)]
    links = y[len(jump):len(jump) + n]
    rest = y[len(jump) + n:]
    return Capture(model, payload_mass, velocity, speed, tuple(float(v) for v in links), float(rest[0]),
                   tuple(float(v) for v in rest[1:1 + dims]), float(rest[-1])), after
