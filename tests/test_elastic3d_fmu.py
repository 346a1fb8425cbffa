"""The three-dimensional elastic cable FMU (`towcable build-fmu --dims 3 --elastic`): it
validates and is the planar elastic FMU in the vertical plane; in a cross-wind its towed
equilibrium lies where the rigid 3-D FMU's does, but for the line's stretch; OSP's
libcosim flies it as fmpy does. Its equations are checked on their own in
test_elastic3d_equations.py."""

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu

from libcosim_master import libcosim_flight
from towcable.cli import main
from towcable.fmu_build import build_cable3d_fmu, build_elastic_fmu
from towcable.model.cable3d_fmu import Cable3dFMU
from towcable.model.elastic_fmu import Elastic3dFMU, ElasticFMU

pytestmark = pytest.mark.slow  # each build of an FMU here takes ~10 s

N = 6
CROSS_WIND = 5.0  # m/s along +y
TIP = ("x_tip", "y_tip", "h_tip")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The 3-D elastic FMU through the CLI, and the planar elastic and rigid 3-D FMUs."""
    out = tmp_path_factory.mktemp("elastic3d") / "elastic3d.fmu"
    assert main(["build-fmu", "--dims", "3", "--elastic", "--links", str(N), "--out", str(out)]) == 0
    return out, build_elastic_fmu(N), build_cable3d_fmu(N)


def test_build_fmu_dims_3_elastic_writes_a_validated_fmu(built, capsys):
    md = read_model_description(str(built[0]))
    assert md.modelExchange.modelIdentifier == f"TowCableElastic3D_n{N}" and md.coSimulation is not None
    names = {v.name for v in md.modelVariables}
    assert {"y[1]", f"vy[{N}]", "ay_a", "wind_cross", "field_v[1]", "EA", "y_tip", "wind_v_a"} <= names


def test_in_still_air_the_3d_elastic_fmu_hangs_as_the_planar_one_in_its_vertical_plane(built):
    with Elastic3dFMU(built[0]) as space, ElasticFMU(built[1]) as plane:
        u3, u2 = np.zeros(4), np.zeros(3)
        tip3 = space.outputs_at(space.x0, u3, list(TIP))
        tip2 = plane.outputs_at(plane.x0, u2, ["x_tip", "h_tip"])
        assert tip3[1] == 0.0 and np.max(np.abs(tip3[[0, 2]] - tip2)) < 1e-9
        xdot = space.derivatives(space.x0, u3)
        assert np.max(np.abs(xdot[6 + 3 * N:6 + 6 * N])) < 1e-6  # m/s^2: at rest in the tow point's frame


def test_in_a_cross_wind_the_elastic_equilibrium_is_the_rigid_one_but_for_the_stretch(built):
    with Elastic3dFMU(built[0], {"wind_cross": CROSS_WIND}) as elastic, \
            Cable3dFMU(built[2], {"wind_cross": CROSS_WIND}) as rigid:
        tip = elastic.outputs_at(elastic.x0, np.zeros(4), [*TIP, "stretch[1]"])
        stretch = sum(elastic.outputs_at(elastic.x0, np.zeros(4), [f"stretch[{j + 1}]" for j in range(N)]))
        rigid_tip = rigid.tip(rigid.x0, np.zeros(4))
        assert tip[1] > 40.0
        for k, name in enumerate(TIP):
            assert abs(tip[k] - rigid_tip[name]) < 2.0 * stretch, name


def test_libcosim_flies_the_3d_elastic_fmu_as_fmpy_does(built):
    """Reeling out in a cross wind while the tow point accelerates across the track."""
    pytest.importorskip("libcosimpy", reason="OSP's libcosim ships wheels for Linux x86-64 only")
    inputs, step, stop = {"u_reel": 3.0, "ay_a": 1.0}, 0.01, 1.0
    rows = libcosim_flight(built[0], {"wind_cross": CROSS_WIND}, inputs, stop, step, TIP, "elastic3d")
    ref = simulate_fmu(str(built[0]), fmi_type="CoSimulation", stop_time=stop, output_interval=step,
                       start_values={"wind_cross": CROSS_WIND, **inputs}, output=list(TIP))
    assert np.ptp(rows[:, 2]) > 0.01  # m: the tip begins to follow the tow point across the track
    for i, name in enumerate(TIP):
        assert np.max(np.abs(rows[:, 1 + i] - np.interp(rows[:, 0], ref["time"], ref[name]))) < 1e-9, name
