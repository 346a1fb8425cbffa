"""fmi2GetDirectionalDerivative against central finite differences."""

import numpy as np
import pytest

from cable_states import WIND, random_state

OUTPUTS = ["x_tip", "h_tip", "vx_tip", "vh_tip", "tension", "deflection_max", "alpha[2]", "x[3]", "h[5]"]


@pytest.mark.parametrize("n", [2, 6])
def test_state_and_input_jacobians_match_central_differences(cable, n):
    fmu = cable(n, WIND)
    rng = np.random.default_rng(10 + n)
    for _ in range(3):
        x = random_state(rng, n, fmu.x0)
        u = rng.uniform(-1, 1, 3)
        jac = fmu.jacobian(x, u)
        f, J = jac.dx, np.hstack([jac.A, jac.B])
        z = np.concatenate([x, u])
        for k in range(len(z)):
            h = 1e-6 * max(1.0, abs(z[k]))
            zp, zm = z.copy(), z.copy()
            zp[k] += h
            zm[k] -= h
            fd = (fmu.derivatives(zp[:fmu.nx], zp[fmu.nx:]) - fmu.derivatives(zm[:fmu.nx], zm[fmu.nx:])) / (2 * h)
            scale = max(np.linalg.norm(fd), 1e-3 * np.linalg.norm(f))
            assert np.linalg.norm(J[:, k] - fd) <= 1e-6 * scale, f"direction {k}"


def test_output_derivatives_match_central_differences(cable):
    n = 6
    fmu = cable(n, WIND)
    rng = np.random.default_rng(7)
    x = random_state(rng, n, fmu.x0)
    u = rng.uniform(-1, 1, 3)
    knowns = fmu.state_names + fmu.input_names
    z = np.concatenate([x, u])
    exact = np.zeros((len(OUTPUTS), len(knowns)))
    fd = np.zeros_like(exact)
    for k, known in enumerate(knowns):
        fmu.set_point(x, u)
        exact[:, k] = fmu.directional(OUTPUTS, [known], np.ones(1))
        h = 1e-6 * max(1.0, abs(z[k]))
        zp, zm = z.copy(), z.copy()
        zp[k] += h
        zm[k] -= h
        fd[:, k] = (fmu.outputs_at(zp[:fmu.nx], zp[fmu.nx:], OUTPUTS)
                    - fmu.outputs_at(zm[:fmu.nx], zm[fmu.nx:], OUTPUTS)) / (2 * h)
    for i, name in enumerate(OUTPUTS):
        assert np.linalg.norm(exact[i] - fd[i]) <= 1e-6 * np.linalg.norm(fd[i]), name


def test_jacobian_vector_product_is_one_directional_call(cable):
    fmu = cable(6, WIND)
    rng = np.random.default_rng(5)
    x = random_state(rng, 6, fmu.x0)
    u = rng.uniform(-1, 1, 3)
    dx, du = rng.normal(size=fmu.nx), rng.normal(size=3)
    jac = fmu.jacobian(x, u)
    assert fmu.jvp(x, u, dx, du) == pytest.approx(jac.A @ dx + jac.B @ du, rel=1e-12, abs=1e-12)


def test_declared_dependencies_cover_every_nonzero_partial(cable):
    """modelDescription's dependencies, checked at points the build did not probe."""
    fmu = cable(6, {**WIND, "m_capture": 50.0})  # with a capture mass, the capture outputs depend on the state
    md = fmu.model_description
    declared = {u.variable.name: {d.name for d in (u.dependencies or [])} for u in md.derivatives + md.outputs}
    rng = np.random.default_rng(99)
    knowns = fmu.state_names + fmu.input_names
    unknowns = list(declared)
    for _ in range(2):
        x = random_state(rng, 6, fmu.x0)
        fmu.set_point(x, rng.uniform(-1, 1, 3))
        for known in knowns:
            d = fmu.directional(unknowns, [known], np.ones(1))
            for name, value in zip(unknowns, d):
                if value != 0.0:
                    assert known in declared[name], f"{name} depends on {known} but does not declare it"
    assert declared["der(x_a)"] == {"vx_a"}
    assert declared["der(omega[3])"] >= {"x_a", "theta[1]", "omega[6]", "l1", "l1_dot", "u_reel"}
    assert "h_a" not in declared["der(omega[3])"]
