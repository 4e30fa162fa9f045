"""Run the test suite inside Blender (or with the bpy module).

    blender -b --factory-startup --python tests/run_in_blender.py -- tests [pytest args]
    python tests/run_in_blender.py tests/blender -q

Calls ``pytest.main`` on the arguments after ``--`` (or after the script name)
and exits with its code.  Blender's bundled Python needs pytest installed
(``blender_python -m pip install pytest``) and the core's dependencies.
"""
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main(argv):
    args = argv[argv.index("--") + 1:] if "--" in argv else argv[1:]
    if ROOT not in sys.path:
        sys.path.insert(0, ROOT)
    os.chdir(ROOT)
    import pytest

    return int(pytest.main(args or ["tests"]))


if __name__ == "__main__":
    code = main(sys.argv)
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # Blender (and the bpy module) must not keep running after the tests
