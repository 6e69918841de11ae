"""The shutdown watchdog (gdls_ik.native._exit_after): it ends the process after its delay unless cancelled, and a
delay it cannot sleep is refused — inf, NaN or 1e300 overflowed the clock's integer nanoseconds (undefined
behaviour) and ended the process at once."""

from __future__ import annotations

import subprocess
import sys

import pytest

from gdls_ik.native._exit_after import Watchdog


def run(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("seconds", ["float('inf')", "float('nan')", "1e300", "-1.0", "1e7"])
def test_a_delay_it_cannot_sleep_is_refused_and_the_process_lives(seconds):
    done = run(
        "import time\nfrom gdls_ik.native._exit_after import Watchdog\n"
        f"try:\n    Watchdog({seconds}, 7, 'fired')\nexcept ValueError as e:\n    print('refused:', e)\n"
        "time.sleep(0.5)\nprint('alive')"
    )
    assert done.returncode == 0 and "refused: seconds must be within [0, 1e6]" in done.stdout and "alive" in done.stdout


def test_it_ends_the_process_with_its_code_unless_cancelled():
    fired = run("import time\nfrom gdls_ik.native._exit_after import Watchdog\nw = Watchdog(0.05, 7, 'fired\\n')\ntime.sleep(30)")
    assert fired.returncode == 7 and fired.stderr == "fired\n"
    cancelled = run(
        "import time\nfrom gdls_ik.native._exit_after import Watchdog\nw = Watchdog(0.05, 7, 'fired')\nw.cancel()\n"
        "time.sleep(0.3)\nprint('alive')"
    )
    assert cancelled.returncode == 0 and cancelled.stdout.strip() == "alive"


def test_the_longest_delay_is_taken():
    Watchdog(1e6, 7).cancel()
