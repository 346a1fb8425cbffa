"""The three-dimensional elastic cable core (model/elastic3d) and the planar elastic one
(model/elastic), compiled on their own beside the rigid cores (cable3d_core.build) and
called by ctypes through the flat-array entry points of tests/cable3d_native, with
cable3d_core's flat parameters."""

from __future__ import annotations

from ctypes import CDLL, byref, c_char_p, c_double, c_int
from dataclasses import dataclass

import numpy as np

from cable3d_core import Cable3d, Planar, _Library, _ptr

# The elastic parameters in the order of the entry points' extra array; the field's
# columns follow it, each field_n long: x, u (along +x), v (+y), w (up).
ELASTIC_PARAMETERS = ["EA", "damping_ratio", "shear_law", "shear_u_ref", "shear_h_ref", "shear_alpha", "shear_z0",
                      "field_n"]
ELASTIC_DEFAULTS = {"EA": 6.283e5, "damping_ratio": 0.05, "shear_law": 0, "shear_u_ref": 0.0, "shear_h_ref": 10.0,
                    "shear_alpha": 0.143, "shear_z0": 0.03}
BAD_INPUT, SINGULAR = 1, 2


def outputs_layout(n: int) -> list[tuple[str, int]]:
    """The packed outputs of the 3-D entry point, in its pack() order."""
    return [("xdot", 6 * n + 8), ("energy", 1), ("power_external", 1), ("power_damping", 1), ("x_tip", 1),
            ("y_tip", 1), ("h_tip", 1), ("vx_tip", 1), ("vy_tip", 1), ("vh_tip", 1), ("m_tip", 1), ("tension", 1),
            ("tension_link", n), ("stretch", n), ("wind_u_a", 1), ("wind_v_a", 1), ("wind_w_a", 1)]


def unpack(flat: np.ndarray, n: int) -> dict[str, np.ndarray | float]:
    out, k = {}, 0
    for name, size in outputs_layout(n):
        out[name] = float(flat[k]) if size == 1 else flat[k:k + size].copy()
        k += size
    return out


def cores(rigid: Cable3d, planar: Planar) -> tuple["Elastic3d", "ElasticPlanar"]:
    """The elastic cores in the libraries cable3d_core.build made: the 3-D one beside the
    rigid 3-D core (for its equilibrium), the planar one beside the planar rigid core."""
    return Elastic3d(rigid.lib), ElasticPlanar(planar.lib)


def _extra(params: dict) -> tuple[np.ndarray, np.ndarray]:
    """The elastic parameters' array and the field's four columns, from params (its
    field_x, field_u, field_v, field_w; ELASTIC_DEFAULTS where not given)."""
    field = [np.asarray(params.get(f"field_{c}", []), dtype=float) for c in "xuvw"]
    m = len(field[0])
    values = {**ELASTIC_DEFAULTS, **params, "field_n": m}
    columns = np.concatenate([c if len(c) == m else np.zeros(m) for c in field]) if m else np.zeros(4)
    return np.array([float(values[k]) for k in ELASTIC_PARAMETERS]), columns


class ElasticPlanar(_Library):
    """model/elastic's elastic_eval: the state derivatives, energy and powers."""

    def __init__(self, lib: CDLL):
        super().__init__(lib, "elastic_sizes")

    def eval(self, params: dict, x, u, dx=None, du=None) -> tuple[np.ndarray, np.ndarray]:
        n = int(params["n"])
        size = 4 * n + 6 + 3
        y, dy = np.zeros(size), np.zeros(size)
        extra, field = _extra(params)
        status = self.lib.elastic_flat_eval(_ptr(self.flat(params)), _ptr(extra), _ptr(field),
                                            _ptr(np.ascontiguousarray(x, float)), _ptr(np.ascontiguousarray(u, float)),
                                            _ptr(None if dx is None else np.ascontiguousarray(dx, float)),
                                            _ptr(None if du is None else np.ascontiguousarray(du, float)),
                                            _ptr(y), _ptr(dy))
        assert status == 0, f"elastic_eval: status {status}"
        return y, dy


class Elastic3d(_Library):
    """model/elastic3d's functions, and the rigid 3-D core's (rigid) linked beside them."""

    def __init__(self, lib: CDLL):
        super().__init__(lib, "cable3d_sizes")
        lib.elastic3d_flat_problem.restype = c_char_p
        self.rigid = Cable3d(lib)

    def eval_raw(self, params: dict, x, u, dx=None, du=None) -> tuple[int, np.ndarray, np.ndarray]:
        """The status and the packed outputs and their derivatives (zero where not written)."""
        n = int(params["n"])
        size = sum(s for _, s in outputs_layout(n))
        y, dy = np.zeros(size), np.zeros(size)
        extra, field = _extra(params)
        status = self.lib.elastic3d_flat_eval(_ptr(self.flat(params)), _ptr(extra), _ptr(field),
                                              _ptr(np.ascontiguousarray(x, float)),
                                              _ptr(np.ascontiguousarray(u, float)),
                                              _ptr(None if dx is None else np.ascontiguousarray(dx, float)),
                                              _ptr(None if du is None else np.ascontiguousarray(du, float)),
                                              _ptr(y), _ptr(dy))
        return status, y, dy

    def eval(self, params: dict, x, u) -> dict:
        status, y, _ = self.eval_raw(params, x, u)
        assert status == 0, f"elastic3d_eval: status {status}"
        return unpack(y, int(params["n"]))

    def equilibrium(self, params: dict, x, u) -> tuple[np.ndarray, int, float]:
        """The state at the towed equilibrium, the Newton steps and the residual (m/s^2)."""
        x = np.array(x, dtype=float)
        extra, field = _extra(params)
        it, res = c_int(), c_double()
        status = self.lib.elastic3d_flat_equilibrium(_ptr(self.flat(params)), _ptr(extra), _ptr(field), _ptr(x),
                                                     _ptr(np.ascontiguousarray(u, float)), byref(it), byref(res))
        assert status == 0, f"elastic3d_equilibrium: status {status} after {it.value} steps, residual {res.value}"
        return x, it.value, res.value

    def problem(self, params: dict) -> str | None:
        extra, field = _extra(params)
        text = self.lib.elastic3d_flat_problem(_ptr(self.flat(params)), _ptr(extra), _ptr(field))
        return None if text is None else text.decode()


@dataclass(frozen=True)
class Layout3:
    """Indices into the 3-D elastic state (elastic3d.h)."""

    n: int

    @property
    def nx(self) -> int:
        return 6 * self.n + 8

    def block(self, k: int) -> slice:
        """Block k of the masses' states: 0 x, 1 y, 2 h, 3 vx, 4 vy, 5 vh."""
        return slice(6 + k * self.n, 6 + (k + 1) * self.n)

    @property
    def l1(self) -> int:
        return 6 + 6 * self.n


def planar_to_3d(x2: np.ndarray, u2: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """The 3-D elastic state and input of a planar elastic one, in the x-h plane."""
    s = Layout3(n)
    x = np.zeros(s.nx)
    x[[0, 2, 3, 5]] = x2[:4]
    for k2, k3 in ((0, 0), (1, 2), (2, 3), (3, 5)):
        x[s.block(k3)] = x2[4 + k2 * n:4 + (k2 + 1) * n]
    x[s.l1], x[s.l1 + 1] = x2[4 + 4 * n], x2[5 + 4 * n]
    return x, np.array([u2[0], u2[1], 0.0, u2[2]])


def from_rigid(rigid: np.ndarray, n: int, lengths: np.ndarray) -> np.ndarray:
    """The 3-D elastic state whose masses sit where the rigid 3-D state's do, unstretched."""
    s = Layout3(n)
    theta, phi = rigid[6:6 + n], rigid[6 + n:6 + 2 * n]
    e = np.column_stack([np.cos(phi) * np.sin(theta), -np.sin(phi), np.cos(phi) * np.cos(theta)])
    r = rigid[:3] - np.cumsum(lengths[:, None] * e, axis=0)
    x = np.zeros(s.nx)
    x[:6] = rigid[:6]
    for k in range(3):
        x[s.block(k)] = r[:, k]
        x[s.block(k + 3)] = rigid[3 + k]
    x[s.l1], x[s.l1 + 1] = rigid[6 + 4 * n], rigid[7 + 4 * n]
    return x

