import subprocess
import sys


def test_import_prints_nothing_on_stdout():
    code = (
        "from dockrl.evaluation.envs.docking.pybullet_quiet import import_pybullet\n"
        "pb = import_pybullet()\n"
        "print('ok', hasattr(pb, 'connect'))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout == "ok True\n"
