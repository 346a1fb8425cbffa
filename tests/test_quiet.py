"""What is not printed: IPOPT's banner (the API prints nothing), and Dask's warning that
the dashboard's port is taken (a study serves no dashboard unless asked)."""

import socket
import subprocess
import sys
import warnings

from towcable.base import cluster

SOLVE = """
import towcable
s = towcable.load_scenario("paper", {"solver.intervals_per_phase": 6, "solver.mesh_tolerance": 0})
assert towcable.solve(s).verified
"""


def test_a_solve_through_the_api_prints_nothing_not_even_ipopts_banner(fmu_path):
    fmu_path(6)  # built here, so that the solve has nothing to build
    r = subprocess.run([sys.executable, "-c", SOLVE], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert r.stdout == "" and "Ipopt" not in r.stderr


def test_a_local_cluster_serves_no_dashboard_unless_asked_so_a_taken_port_8787_says_nothing():
    taken = socket.socket()
    try:
        taken.bind(("", 8787))  # as another cluster's dashboard would (or it is taken already)
        taken.listen()
    except OSError:
        pass
    try:
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            with cluster.client(workers=1) as c:
                assert c.submit(sum, [1, 2]).result() == 3
                assert c.cluster.scheduler.http_server.port != 8787
    finally:
        taken.close()
    assert not [w for w in seen if "8787" in str(w.message)]
