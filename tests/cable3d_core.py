"""The three-dimensional cable core (model/cable3d) and the planar one (model/cable.c)
compiled on their own, without FMI, and called by ctypes through the flat-array entry
points of tests/cable3d_native; and independent Python references for the 3-D model:
its kinematics, its energy and a static force balance of the towed cable."""

from __future__ import annotations

import subprocess
from ctypes import CDLL, POINTER, byref, c_char_p, c_double, c_int
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from towcable.fmi.compiled import compiler
from towcable.fmu_build.c_header import c_sizes
from towcable.model import ELASTIC3D_DIR, ELASTIC_DIR, SOURCE_DIR, TABLE_PATH, VariableTable

HERE = Path(__file__).parent
NATIVE = HERE / "cable3d_native"
CABLE3D_DIR = SOURCE_DIR / "cable3d"
TABLE3D_PATH = CABLE3D_DIR / "variables.toml"
VECTOR_CLONES_DIR = SOURCE_DIR.parent / "fmi" / "native"
# The FMU build's warnings, at -O2 in C99; the passes for any CPU alone (their AVX2
# clones take ten times as long to compile and give the same results bit for bit).
CFLAGS = ["-std=c99", "-O2", "-fPIC", "-Wall", "-Wextra", "-DVECTOR_CLONES="]
JACOBIAN_TANGENTS = 4

# The flat parameter array's scalars, in the order of flat_params.h; then four wind-table
# columns: wind_table_x, wind_table_v, wind_table_cross, wind_table_vertical.
PARAMETERS = ["n", "m_end", "d", "rho_cable", "A_end", "CD_end", "rho_air", "g", "l", "CD_f", "CD_basic",
              "wind_speed", "wind_pulse_A", "wind_pulse_x0", "wind_pulse_x1", "wind_table_n", "m_capture",
              "wind_cross", "wind_vertical"]
COLUMNS = ["wind_table_x", "wind_table_v", "wind_table_cross", "wind_table_vertical"]

BAD_INPUT, SINGULAR = 1, 2
SCALAR_OUTPUTS = {"x_tip", "y_tip", "h_tip", "vx_tip", "vy_tip", "vh_tip", "tension", "deflection_max", "impulse_winch",
                  "impulse_tow_x", "impulse_tow_y", "impulse_tow_h", "capture_energy_loss"}


def outputs_layout(n: int, planar: bool = False) -> list[tuple[str, int]]:
    """The packed outputs' names and lengths, in the order of the entry points' pack()."""
    if planar:
        return [("xdot", 2 * n + 6), ("x_tip", 1), ("h_tip", 1), ("vx_tip", 1), ("vh_tip", 1), ("x", n), ("h", n),
                ("tension", 1), ("tension_link", n), ("deflection_max", 1), ("alpha", n), ("omega_captured", n),
                ("impulse_link", n), ("impulse_winch", 1), ("impulse_tow_x", 1), ("impulse_tow_h", 1),
                ("capture_energy_loss", 1)]
    return [("xdot", 4 * n + 8), ("x_tip", 1), ("y_tip", 1), ("h_tip", 1), ("vx_tip", 1), ("vy_tip", 1),
            ("vh_tip", 1), ("x", n), ("y", n), ("h", n), ("tension", 1), ("tension_link", n),
            ("deflection_max", 1), ("alpha", n), ("omega_captured", n), ("omega_phi_captured", n),
            ("impulse_link", n), ("impulse_winch", 1), ("impulse_tow_x", 1), ("impulse_tow_y", 1),
            ("impulse_tow_h", 1), ("capture_energy_loss", 1)]


def unpack(flat: np.ndarray, n: int, planar: bool = False) -> dict[str, np.ndarray | float]:
    """The packed outputs by name: the scalars as floats, the rest as arrays."""
    out, k = {}, 0
    for name, size in outputs_layout(n, planar):
        out[name] = float(flat[k]) if name in SCALAR_OUTPUTS else flat[k:k + size].copy()
        k += size
    return out


def packed_size(n: int, planar: bool = False) -> int:
    return sum(size for _, size in outputs_layout(n, planar))


def default_params(n: int) -> dict:
    """The start values of the 3-D table's parameters (the planar table's and its own)."""
    table = VariableTable(n, TABLE3D_PATH)
    params = {"n": n}
    for name in PARAMETERS[1:]:
        params[name] = float(table[name].start)
    for name in COLUMNS:
        params[name] = np.array([float(v.start) for v in table.array(name)])
    return params


# ------------------------------------------------------------------ building


def _sizes_header(folder: Path, table_path: Path) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "towcable_sizes.h").write_text(c_sizes(VariableTable(1, table_path)))


def _objects(folder: Path, sources: list[tuple[Path, list[str]]]) -> list[subprocess.Popen]:
    """Starts compiling each source (with its own extra flags) to an object in folder."""
    includes = [f"-I{d}" for d in (folder, ELASTIC3D_DIR, ELASTIC_DIR, CABLE3D_DIR, SOURCE_DIR, VECTOR_CLONES_DIR,
                                   NATIVE)]
    return [subprocess.Popen([*compiler(), *CFLAGS, *extra, *includes, "-c", str(src),
                              "-o", str(folder / f"{src.stem}.o")],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True) for src, extra in sources]


def build(root: Path) -> tuple["Cable3d", "Planar"]:
    """Compiles both cores and their entry points under root (in parallel) and loads them;
    the elastic lines' beside them, in the same libraries (elastic3d_core)."""
    planar_dir, core_dir = root / "planar", root / "cable3d"
    _sizes_header(planar_dir, TABLE_PATH)
    _sizes_header(core_dir, TABLE3D_PATH)
    jobs = {planar_dir: _objects(planar_dir, [(SOURCE_DIR / "cable.c", []), (NATIVE / "planar_flat.c", []),
                                              (ELASTIC_DIR / "elastic.c", []), (NATIVE / "elastic_flat.c", [])]),
            core_dir: _objects(core_dir, [(CABLE3D_DIR / "cable3d.c", []), (SOURCE_DIR / "cable.c", []),
                                          (NATIVE / "cable3d_flat.c", []), (ELASTIC3D_DIR / "elastic3d.c", []),
                                          (NATIVE / "elastic3d_flat.c", []),
                                          (NATIVE / "cable3d_passes.c",
                                           [f"-DCABLE3D_JACOBIAN_TANGENTS={JACOBIAN_TANGENTS}"])])}
    libs = {}
    for folder, running in jobs.items():
        for p in running:
            output = p.communicate()[0]
            if p.returncode != 0:
                raise RuntimeError(f"compiling {' '.join(p.args)} failed:\n{output}")
        lib = folder / "lib.so"
        objects = [str(o) for o in sorted(folder.glob("*.o"))]
        subprocess.run([*compiler(), "-shared", "-o", str(lib), *objects, "-lm"], check=True)
        libs[folder] = CDLL(str(lib))
    return Cable3d(libs[core_dir]), Planar(libs[planar_dir])


def _ptr(a: np.ndarray | None):
    return None if a is None else a.ctypes.data_as(POINTER(c_double))


class _Library:
    def __init__(self, lib: CDLL, sizes_name: str):
        self.lib = lib
        sizes = (c_int * 3)()
        getattr(lib, sizes_name)(sizes)
        self.max_links, self.table_max, scalars = sizes
        assert scalars == len(PARAMETERS)

    def flat(self, params: dict) -> np.ndarray:
        f = np.zeros(len(PARAMETERS) + len(COLUMNS) * self.table_max)
        f[:len(PARAMETERS)] = [params.get(name, 0.0) for name in PARAMETERS]
        for k, name in enumerate(COLUMNS):
            column = np.asarray(params.get(name, []), dtype=float)
            f[len(PARAMETERS) + k * self.table_max:][:len(column)] = column
        return f


class Planar(_Library):
    """model/cable.c's cable_eval."""

    def __init__(self, lib: CDLL):
        super().__init__(lib, "planar_sizes")

    def eval(self, params: dict, x, u) -> dict:
        n = int(params["n"])
        out = np.zeros(packed_size(n, planar=True))
        x, u = np.ascontiguousarray(x, float), np.ascontiguousarray(u, float)
        status = self.lib.planar_eval(_ptr(self.flat(params)), _ptr(x), _ptr(u), _ptr(out))
        assert status == 0, f"planar cable_eval: status {status}"
        return unpack(out, n, planar=True)


class Cable3d(_Library):
    """model/cable3d's functions."""

    def __init__(self, lib: CDLL):
        super().__init__(lib, "cable3d_sizes")
        lib.cable3d_flat_problem.restype = c_char_p

    def eval_raw(self, params: dict, x, u, dx=None, du=None) -> tuple[int, np.ndarray, np.ndarray]:
        """The status and the packed outputs and derivatives (zero where not written)."""
        n = int(params["n"])
        y, dy = np.zeros(packed_size(n)), np.zeros(packed_size(n))
        x, u = np.ascontiguousarray(x, float), np.ascontiguousarray(u, float)
        dx = None if dx is None else np.ascontiguousarray(dx, float)
        du = None if du is None else np.ascontiguousarray(du, float)
        status = self.lib.cable3d_flat_eval(_ptr(self.flat(params)), _ptr(x), _ptr(u), _ptr(dx), _ptr(du),
                                            _ptr(y), _ptr(dy))
        return status, y, dy

    def eval(self, params: dict, x, u) -> dict:
        status, y, _ = self.eval_raw(params, x, u)
        assert status == 0, f"cable3d_eval: status {status}"
        return unpack(y, int(params["n"]))

    def equilibrium(self, params: dict, x, u) -> tuple[np.ndarray, int, float]:
        """The state with the equilibrium angles, the Newton steps and the residual."""
        x = np.array(x, dtype=float)
        u = np.ascontiguousarray(u, float)
        it, res = c_int(), c_double()
        status = self.lib.cable3d_flat_equilibrium(_ptr(self.flat(params)), _ptr(x), _ptr(u), byref(it), byref(res))
        assert status == 0, f"cable3d_equilibrium: status {status} after {it.value} steps, residual {res.value}"
        return x, it.value, res.value

    def jacobian_columns(self, params: dict, x, u) -> np.ndarray:
        """The packed output derivatives by every known (rows), from the multi-tangent passes."""
        n = int(params["n"])
        size = packed_size(n)
        cols = np.zeros((4 * n + 8 + 4, size))
        status = self.lib.cable3d_flat_jacobian(_ptr(self.flat(params)), _ptr(np.ascontiguousarray(x, float)),
                                                _ptr(np.ascontiguousarray(u, float)), size, _ptr(cols))
        assert status == 0
        return cols

    def mass_matrix(self, params: dict, x, u) -> np.ndarray:
        q = 2 * int(params["n"])
        M = np.zeros((q, q))
        status = self.lib.cable3d_flat_mass_matrix(_ptr(self.flat(params)), _ptr(np.ascontiguousarray(x, float)),
                                                   _ptr(np.ascontiguousarray(u, float)), _ptr(M))
        assert status == 0
        return M

    def problem(self, params: dict) -> str | None:
        text = self.lib.cable3d_flat_problem(_ptr(self.flat(params)))
        return None if text is None else text.decode()


# ------------------------------------------------------------------ state layout


@dataclass(frozen=True)
class Layout:
    """Indices into the 3-D state (cable3d.h)."""

    n: int

    @property
    def nx(self) -> int:
        return 4 * self.n + 8

    @property
    def theta(self) -> slice:
        return slice(6, 6 + self.n)

    @property
    def phi(self) -> slice:
        return slice(6 + self.n, 6 + 2 * self.n)

    @property
    def omega(self) -> slice:
        return slice(6 + 2 * self.n, 6 + 3 * self.n)

    @property
    def omega_phi(self) -> slice:
        return slice(6 + 3 * self.n, 6 + 4 * self.n)

    @property
    def l1(self) -> int:
        return 6 + 4 * self.n

    @property
    def l1_dot(self) -> int:
        return 7 + 4 * self.n


def planar_to_3d(x2: np.ndarray, u2: np.ndarray, n: int, y_a: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The 3-D state and input of a planar one (in the x-h plane at cross-track position y_a)."""
    s = Layout(n)
    x = np.zeros(s.nx)
    x[[0, 2, 3, 5]] = x2[:4]
    x[1] = y_a
    x[s.theta] = x2[4:4 + n]
    x[s.omega] = x2[4 + n:4 + 2 * n]
    x[s.l1], x[s.l1_dot] = x2[4 + 2 * n], x2[5 + 2 * n]
    return x, np.array([u2[0], u2[1], 0.0, u2[2]])


# ------------------------------------------------------------------ independent references


def directions(theta, phi):
    """Link directions (lower end -> upper end) and their derivatives by theta and phi, (n, 3) each."""
    st, ct, sp, cp = np.sin(theta), np.cos(theta), np.sin(phi), np.cos(phi)
    e = np.column_stack([cp * st, -sp, cp * ct])
    et = np.column_stack([cp * ct, np.zeros_like(theta), -cp * st])
    ep = np.column_stack([-sp * st, -cp, -sp * ct])
    return e, et, ep


def link_lengths(params: dict, l1: float) -> np.ndarray:
    n = int(params["n"])
    return np.array([l1] + [params["l"]] * (n - 1))


def lumped_masses(params: dict, lengths: np.ndarray) -> np.ndarray:
    """Half of each link's cable to each of its ends (link 1's upper half on the aircraft), the body on the tip."""
    mu = params["rho_cable"] * np.pi * params["d"] ** 2 / 4
    m = 0.5 * mu * lengths
    m[:-1] += 0.5 * mu * lengths[1:]
    m[-1] += params["m_end"]
    return m


def kinematics(params: dict, x: np.ndarray, rates: np.ndarray | None = None):
    """Positions and velocities of the tow point (row 0) and the masses, (n + 1, 3) each;
    `rates` (theta', phi') replaces the state's."""
    n = int(params["n"])
    s = Layout(n)
    L = link_lengths(params, x[s.l1])
    e, et, ep = directions(x[s.theta], x[s.phi])
    w, nu = (x[s.omega], x[s.omega_phi]) if rates is None else (rates[:n], rates[n:])
    Ld = np.zeros(n)
    Ld[0] = x[s.l1_dot]
    steps_r = L[:, None] * e
    steps_v = Ld[:, None] * e + L[:, None] * (et * w[:, None] + ep * nu[:, None])
    r = np.vstack([x[0:3], x[0:3] - np.cumsum(steps_r, axis=0)])
    v = np.vstack([x[3:6], x[3:6] - np.cumsum(steps_v, axis=0)])
    return r, v


def energy(params: dict, x: np.ndarray) -> float:
    """Kinetic plus potential energy of the lumped masses in the tow point's frame."""
    s = Layout(int(params["n"]))
    r, v = kinematics(params, x)
    m = lumped_masses(params, link_lengths(params, x[s.l1]))
    rel = v[1:] - v[0]
    return float(0.5 * np.sum(m * np.sum(rel * rel, axis=1)) + params["g"] * np.sum(m * (r[1:, 2] - r[0, 2])))


def link_aero(params: dict, L: float, va: np.ndarray, e: np.ndarray) -> np.ndarray:
    """Cross-flow drag of the normal air-relative velocity plus skin friction along -v, on a link."""
    vn = va - e * (va @ e)
    q = -0.5 * params["rho_air"] * params["d"] * L
    return q * (params["CD_basic"] * np.linalg.norm(vn) * vn + params["CD_f"] * np.linalg.norm(va) * va)


def static_towed_cable(params: dict, l1: float, air_velocity: np.ndarray) -> np.ndarray:
    """Mass positions relative to the tow point of a cable towed steadily in uniform air
    (every mass at the air-relative velocity `air_velocity`), from the static force balance
    of the masses outboard of each link, solved from the tip up: the link's tension along
    its direction e_k balances their gravity, the body's drag, the aerodynamic forces of
    the links below and the lower half of link k's own, f_k(e_k)/2 (which is why e_k is
    solved for, by Newton on its two angles)."""
    n = int(params["n"])
    L = link_lengths(params, l1)
    m = lumped_masses(params, L)
    va = np.asarray(air_velocity, float)
    body = -0.5 * params["rho_air"] * params["CD_end"] * params["A_end"] * np.linalg.norm(va) * va
    outboard = body.copy()  # the loads on the masses outboard of the link being solved, less its own
    e_links = np.zeros((n, 3))
    angles = np.zeros(2)
    for k in range(n - 1, -1, -1):
        outboard = outboard + np.array([0.0, 0.0, -m[k] * params["g"]])

        def unbalanced(a):
            e, et, ep = (d[0] for d in directions(np.array([a[0]]), np.array([a[1]])))
            load = outboard + 0.5 * link_aero(params, L[k], va, e)
            return np.array([et @ load, ep @ load]), e, load

        for _ in range(50):
            g, e, load = unbalanced(angles)
            if np.max(np.abs(g)) < 1e-12 * np.linalg.norm(load):
                break
            h = 1e-7
            J = np.column_stack([(unbalanced(angles + h * d)[0] - unbalanced(angles - h * d)[0]) / (2 * h)
                                 for d in np.eye(2)])
            angles = angles - np.linalg.solve(J, g)
        g, e, load = unbalanced(angles)
        assert np.max(np.abs(g)) < 1e-9 * np.linalg.norm(load), "static balance did not converge"
        assert load @ e < 0  # the link pulls the masses below it up along e: it is in tension
        e_links[k] = e
        outboard = outboard + link_aero(params, L[k], va, e)  # link k's whole force, for the links above
    return -np.cumsum(L[:, None] * e_links, axis=0)
