"""`synergyfit loadtest` end to end, small: devices, dashboards and 3D viewers on a
real server, every row checked; its exit status says whether everything was clean."""

import re
import subprocess

from backend.local.localserver import synergyfit_command


def test_a_small_loadtest_with_dashboards_and_3d_viewers_is_clean():
    command = [*synergyfit_command(), "loadtest", "--sessions", "3", "--reaches", "8"]
    done = subprocess.run(
        [*command, "--pace", "0.2", "--watch", "2", "--timeout", "120"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "database: 24 rows, 0 lost, 0 duplicated, 0 sessions with gaps" in done.stdout
    assert "dashboards: 2 of 2 saw every iteration once, in order" in done.stdout
    viewers = re.search(r"3D viewers: (\d) of 2 were sent their scene: (\d+) messages", done.stdout)
    assert viewers and viewers[1] == "2" and int(viewers[2]) >= 2 * 8, done.stdout
